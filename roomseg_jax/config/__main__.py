"""``python -m roomseg_jax.config``: the Markdown key table (README.md's "Configuration keys")."""

from roomseg_jax.config.table import key_table

print(key_table())
