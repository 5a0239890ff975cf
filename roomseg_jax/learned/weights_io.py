"""Policy weights and training checkpoints on disk (npz), sha256-checked like the detector's.

- Shipped weights: ``weights/policy.npz`` (the parameter pytree, keys ``layer/name``) with
  ``weights/manifest.json`` (sha256, policy / rollout / PPO configuration, train seeds, steps, wall
  time, machine). :func:`load_weights` checks the file's sha256 against the manifest and every array's
  name, shape and dtype against the policy configuration; a mismatch is a :class:`WeightsError` that
  names the file and what was expected against what was found.
- Checkpoints (``train.py --resume``): one npz holding the parameters, the optimizer state's leaves,
  the update step and a JSON record (counters, configuration, the learning-curve rows so far).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.checksums import sha256_file
from roomseg_jax.learned import policy as pol

__all__ = ["WeightsError", "WEIGHTS_DIR", "sha256_file", "save_params", "load_weights", "save_checkpoint",
           "load_checkpoint", "flat_params", "unflat_params"]

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
WEIGHTS_FILE = "policy.npz"


class WeightsError(ValueError):
    """Weights that fail verification (sha256, names, shapes, dtypes, non-finite values)."""




def flat_params(params: dict) -> dict[str, np.ndarray]:
    return {f"{layer}/{name}": np.asarray(v) for layer, d in params.items() for name, v in d.items()}


def unflat_params(flat: dict[str, np.ndarray]) -> dict:
    out: dict = {}
    for k, v in flat.items():
        layer, name = k.split("/")
        out.setdefault(layer, {})[name] = jnp.asarray(v)
    return out


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An npz (``np.load`` reads it) with fixed member dates and order: the same arrays give the same
    bytes, hence the same sha256 (``np.savez`` stamps the current time)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name in sorted(arrays):
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(arrays[name]), allow_pickle=False)
            zf.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0)), member.getvalue())
    return buf.getvalue()


def save_params(path, params: dict) -> str:
    """Writes the parameter pytree as an npz (atomically); returns its sha256."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(_npz_bytes(flat_params(params)))
    tmp.replace(path)
    return sha256_file(path)


def check_params(flat: dict[str, np.ndarray], cfg: pol.PolicyConfig, where: str) -> None:
    """Raises WeightsError unless ``flat`` has exactly the arrays of ``cfg`` (names, shapes, float32, finite)."""
    want = {f"{layer}/{name}": tuple(s) for layer, d in pol.param_shapes(cfg).items() for name, s in d.items()}
    missing, extra = sorted(set(want) - set(flat)), sorted(set(flat) - set(want))
    if missing or extra:
        raise WeightsError(f"policy weights {where}: arrays do not match the policy configuration "
                           f"{cfg.to_dict()}: missing {missing}, unexpected {extra}")
    for k, shape in want.items():
        got = flat[k]
        if tuple(got.shape) != shape:
            raise WeightsError(f"policy weights {where}: {k} has shape {tuple(got.shape)}, expected {shape}")
        if got.dtype != np.float32:
            raise WeightsError(f"policy weights {where}: {k} has dtype {got.dtype}, expected float32")
        if not np.all(np.isfinite(got)):
            raise WeightsError(f"policy weights {where}: {k} holds non-finite values")


def load_weights(directory=WEIGHTS_DIR, verify: bool = True) -> tuple[dict, dict]:
    """(params, manifest) from ``directory`` (``policy.npz`` + ``manifest.json``).

    With ``verify`` the file's sha256 must equal the manifest's; the arrays must match the manifest's
    policy configuration. Raises WeightsError (file, expected vs got) otherwise, FileNotFoundError
    when a file is absent."""
    directory = Path(directory)
    mpath = directory / "manifest.json"
    if not mpath.is_file():
        raise FileNotFoundError(f"no policy manifest at {mpath} (train one: python -m roomseg_jax.learned.train)")
    manifest = json.loads(mpath.read_text())
    path = directory / manifest.get("weights_file", WEIGHTS_FILE)
    if not path.is_file():
        raise FileNotFoundError(f"policy weights {path} named by {mpath} are missing")
    if verify:
        got, expected = sha256_file(path), manifest.get("sha256")
        if got != expected:
            raise WeightsError(f"policy weights {path} fail verification: sha256 {got} != "
                               f"{expected} (manifest {mpath})")
    try:
        with np.load(path, allow_pickle=False) as z:
            flat = {k: z[k] for k in z.files}
    except Exception as err:  # a corrupt zip / npy: say which file
        raise WeightsError(f"policy weights {path} cannot be read: {err}") from err
    cfg = pol.PolicyConfig.from_dict(manifest["policy"])
    check_params(flat, cfg, str(path))
    return unflat_params(flat), manifest


# ------------------------------------------------------------------ checkpoints
def save_checkpoint(path, state, record: dict) -> None:
    """``state``: ``ppo.TrainState``; ``record``: JSON-able dict (counters, configs, curve rows)."""
    arrays = {f"params/{k}": v for k, v in flat_params(state.params).items()}
    for i, leaf in enumerate(jax.tree.leaves(state.opt_state)):
        arrays[f"opt/{i:04d}"] = np.asarray(leaf)
    arrays["step"] = np.asarray(state.step)
    arrays["record"] = np.frombuffer(json.dumps(record).encode(), np.uint8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(_npz_bytes(arrays))
    tmp.replace(path)


def load_checkpoint(path, template, cfg: pol.PolicyConfig):
    """(TrainState, record) from a checkpoint; ``template``: a TrainState of the same optimizer
    (its tree structure restores the optimizer state). Raises WeightsError on a mismatch."""
    path = Path(path)
    with np.load(path, allow_pickle=False) as z:
        files = set(z.files)
        flat = {k[len("params/"):]: z[k] for k in files if k.startswith("params/")}
        opt = [z[k] for k in sorted(k for k in files if k.startswith("opt/"))]
        step = z["step"]
        record = json.loads(bytes(z["record"]).decode())
    check_params(flat, cfg, str(path))
    leaves, treedef = jax.tree.flatten(template.opt_state)
    if len(leaves) != len(opt) or any(np.shape(a) != np.shape(b) for a, b in zip(leaves, opt)):
        raise WeightsError(f"checkpoint {path}: optimizer state does not match this optimizer "
                           f"({len(opt)} arrays, expected {len(leaves)})")
    opt_state = jax.tree.unflatten(treedef, [jnp.asarray(a) for a in opt])
    state = template.replace(params=unflat_params(flat), opt_state=opt_state, step=jnp.asarray(step, jnp.int32))
    return state, record
