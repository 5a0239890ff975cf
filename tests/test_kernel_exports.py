"""The public kernel API: every declared name resolves, and nothing undeclared is promised."""

import roomseg_jax.kernels as kernels


def test_every_declared_export_resolves():
    for name in kernels.__all__:
        assert getattr(kernels, name) is not None, name


def test_unknown_name_is_an_attribute_error():
    import pytest
    with pytest.raises(AttributeError, match="no attribute"):
        kernels.no_such_kernel  # noqa: B018
