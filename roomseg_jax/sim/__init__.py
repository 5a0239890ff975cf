"""The embedded world that stands in for Habitat + Gibson: scenes, generator, loaders, environment."""
