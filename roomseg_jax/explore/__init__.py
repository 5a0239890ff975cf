"""Host-side controller: door extraction, frontiers, topology map, policy, batch runner."""
