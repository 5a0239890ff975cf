"""The output-folder contract of the commands that write a run folder (``roomseg run``, ``demo``,
``segment``, the experiment scripts through them; issue 39). Standard library only (numpy and cv2
load when an episode's files are checked), so the checks come before jax is imported.

* **What the project wrote** is listed in :data:`MANIFEST` next to the fingerprint, written before
  the first episode: the run files and the episode folders the run will write (``episode_<k>`` and
  their temporary ``episode_<k>.tmp``). ``--fresh`` removes exactly the entries listed there that
  exist, nothing else; a folder of an older version (a fingerprint, no manifest) is read as listing
  the run files and the *folders* named ``episode_<digits>``. A user's own file is never removed,
  whatever its name, and a run that would write over an entry it did not write is refused.
* **Where a run may go**: an empty ``--out`` is refused, and so are the current folder, the home
  folder and the file-system root when they hold anything but a run of this project.
* **Resume** (:func:`check_run_folder`): a folder holding a run resumes only when its fingerprint is
  the same (``run``: map content, starts, seed, method, configuration; ``demo``: scenes, starts,
  configuration); otherwise it is refused, naming the parts that differ, with ``--fresh`` to start
  again.
* **Damaged episodes** (:func:`damaged_episodes`, :func:`drop_damaged`): a finished episode folder
  whose JSON or ``.npy`` files do not read (a truncated ``metrics.json``) is named and removed, so the
  runner computes that episode again; it is deterministic, so the result is the one it lost.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from pathlib import Path

from roomseg_jax.usage import UsageError, fail, one_line

FINGERPRINT = "run_fingerprint.json"
MANIFEST = "run_manifest.json"
# what a run writes beside its episode folders
RUN_FILES = ("summary.json", "config.json", "episodes.csv", FINGERPRINT, MANIFEST)
EPISODE_DIR = re.compile(r"episode_\d+(\.tmp)?")
ERROR_LOG = re.compile(r"roomseg-[a-z-]+-error-.*\.log")     # cli._log_path: an internal error's log


def _plain(obj):
    return json.loads(json.dumps(obj, sort_keys=True, default=str))


# ----------------------------------------------------------------------------- where a run may go
def _protected(p: Path) -> str | None:
    """'the current folder' / 'your home folder' / 'the file-system root' when ``p`` is one of them."""
    real = Path(os.path.realpath(p))
    for what, other in (("the current folder", os.curdir), ("your home folder", os.path.expanduser("~")),
                        ("the file-system root", real.anchor or "/")):
        if real == Path(os.path.realpath(other)):
            return what
    return None


def check_place(option: str, path) -> None:
    """``path`` may hold a run folder: not an empty string; the current, home or root folder only
    while it is empty or already holds a run of this project (its manifest)."""
    if str(path).strip() == "":
        fail(option, "''", "an empty path; name a folder (it is created if missing)")
    p = Path(path)
    what = _protected(p) if p.is_dir() else None
    if what is None or (p / MANIFEST).is_file():
        return
    entries = [e.name for e in p.iterdir() if not e.name.startswith(".")]
    if entries:
        fail(option, p, f"is {what} and holds {len(entries)} entries (e.g. {sorted(entries)[0]!r}); a run "
                        "there would mix with them: name a new or empty folder")


# ----------------------------------------------------------------------------- the manifest
def planned(n_episodes: int, extra: tuple[str, ...] = ()) -> list[str]:
    """The entries a run of ``n_episodes`` writes into its folder (``extra``: a command's own files)."""
    eps = [f"episode_{k}{tmp}" for k in range(n_episodes) for tmp in ("", ".tmp")]
    return sorted(set(RUN_FILES) | set(extra)) + eps


def owned(out) -> set[str]:
    """The entries of ``out`` that this project wrote: its manifest's names, or (a fingerprint but no
    readable manifest: an older version) the run files and the folders named ``episode_<digits>``.
    Empty for a folder that holds no run."""
    out = Path(out)
    try:
        names = json.loads((out / MANIFEST).read_text())["entries"]
        if isinstance(names, list) and all(isinstance(n, str) and "/" not in n and n not in ("", ".", "..")
                                           for n in names):
            return set(names) | {MANIFEST}
    except (OSError, ValueError, KeyError, TypeError):
        pass
    if not (out / FINGERPRINT).exists():
        return set()
    return {n for n in RUN_FILES} | {p.name for p in out.iterdir()
                                     if EPISODE_DIR.fullmatch(p.name) and p.is_dir() and not p.is_symlink()}


def write_manifest(out, entries) -> Path:
    """Writes ``out/run_manifest.json`` (the entries the run writes) atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / (MANIFEST + ".tmp")
    tmp.write_text(json.dumps({"entries": sorted(set(entries) | {MANIFEST})}, indent=1) + "\n")
    os.replace(tmp, out / MANIFEST)
    return out / MANIFEST


def _holds_run(out: Path) -> bool:
    return any(EPISODE_DIR.fullmatch(p.name) and p.is_dir() for p in out.iterdir()) or \
        any((out / n).exists() for n in RUN_FILES)


def _foreign(out: Path, ours: set[str]) -> list[str]:
    """Entries of ``out`` this project did not write (hidden files and error logs aside)."""
    return sorted(p.name for p in out.iterdir() if p.name not in ours and not p.name.startswith(".")
                  and not ERROR_LOG.fullmatch(p.name))


def check_run_folder(out, parts: dict, fresh: bool, entries=None, option: str = "--out") -> None:
    """``out`` must be new, empty, or hold a run of the same fingerprint (``parts``; a subset may be
    checked early, before the configuration is resolved). Refused: a run with other arguments, run
    outputs without a fingerprint, a folder of other files without ``fresh``, and (``entries``: what
    the run will write) an entry the run would overwrite that no run of this project wrote."""
    out = Path(out)
    check_place(option, out)
    if not out.is_dir():
        return
    ours = owned(out)
    fp = out / FINGERPRINT
    if not fp.is_file():
        if _holds_run(out) and not ours:
            fail(option, out, f"holds run outputs without {FINGERPRINT} (another run, or one from an older "
                              "version): choose a new folder, or move them away first")
        if _foreign(out, ours) and not fresh:
            other = _foreign(out, ours)
            fail(option, out, f"is not empty and holds no roomseg run ({len(other)} entries, e.g. {other[0]!r}); "
                              "choose a new or empty folder, or add --fresh to write the run beside them")
    elif not fresh:
        try:
            old = json.loads(fp.read_text())["parts"]
            assert isinstance(old, dict)
        except (OSError, ValueError, KeyError, TypeError, AssertionError):
            fail(option, out, f"its {FINGERPRINT} is damaged; add --fresh to clear the run, or choose a new folder")
        diff = [k for k, v in _plain(parts).items() if old.get(k) != v]
        if diff:
            fail(option, out, f"holds a run with other arguments ({', '.join(diff)} differ); add --fresh to "
                              "clear its episodes, or choose a new folder")
    check_clashes(out, entries or (), option, ours)


def check_clashes(out, entries, option: str = "--out", ours: set[str] | None = None) -> None:
    """Refuses when an entry a command will write (``entries``) exists in ``out`` and this project
    did not write it (a user's file would be overwritten)."""
    out = Path(out)
    if not out.is_dir():
        return
    ours = owned(out) if ours is None else ours
    clash = sorted(n for n in entries if n not in ours and os.path.lexists(out / n))
    if clash:
        fail(option, out, f"holds {clash[0]!r}, which this command would write over and no roomseg command "
                          "wrote; move it away or choose a new folder")


def clear_run(out) -> list[str]:
    """Removes the entries of ``out`` that this project wrote (:func:`owned`); returns their names.
    Everything else is left alone."""
    out, gone = Path(out), []
    if not out.is_dir():
        return gone
    for name in sorted(owned(out), key=lambda n: n == MANIFEST):    # the manifest last
        p = out / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif os.path.lexists(p):
            p.unlink()
        else:
            continue
        gone.append(name)
    return gone


def write_fingerprint(out, parts: dict, record: dict | None = None, entries=None) -> Path:
    """Writes ``out/run_fingerprint.json`` atomically (temporary file + rename), and the manifest
    (``entries``: what the run writes) first, so that no file of the run is ever unlisted."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_manifest(out, set(entries or ()) | set(RUN_FILES) | owned(out))
    parts = _plain(parts)
    blob = json.dumps(parts, sort_keys=True).encode()
    doc = {"sha256": hashlib.sha256(blob).hexdigest(), "parts": parts, "args": _plain(record or {})}
    tmp = out / (FINGERPRINT + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, out / FINGERPRINT)
    return out / FINGERPRINT


# ----------------------------------------------------------------------------- damaged episodes
def _unreadable(path: Path) -> str | None:
    """Why ``path`` (an episode's .json / .npy) does not read, or None."""
    try:
        if path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".npy":
            import numpy as np
            np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, UnicodeDecodeError) as e:
        return f"{type(e).__name__}: {str(e)[:120]}"
    return None


def damaged_episodes(out, n_episodes: int) -> list[tuple[str, str]]:
    """[(path of the first damaged file, why)] of each finished episode folder of ``out`` (one with a
    ``metrics.json``) whose ``metrics.json`` is not a JSON object or whose JSON / ``.npy`` files do
    not read, and of each ``episode_<k>`` that is not a folder (the run writes a folder there)."""
    found = []
    for k in range(n_episodes):
        folder = Path(out) / f"episode_{k}"
        if os.path.lexists(folder) and (folder.is_symlink() or not folder.is_dir()):
            found.append((str(folder), "not a folder"))
            continue
        metrics = folder / "metrics.json"
        if not metrics.is_file():
            continue
        for f in sorted(folder.iterdir(), key=lambda p: p.name != "metrics.json"):
            why = _unreadable(f) if f.suffix in (".json", ".npy") and f.is_file() else None
            if why is None and f == metrics:
                try:
                    if not isinstance(json.loads(f.read_text()), dict):
                        why = "not a JSON object"
                except (OSError, ValueError):
                    why = "unreadable"
            if why is not None:
                found.append((str(f), why))
                break
    return found


def drop_damaged(out, n_episodes: int, say=print) -> list[str]:
    """Removes each damaged finished episode folder (``say``: one line each, naming the file), so
    that the run computes it again. Called once the manifest lists every episode folder of the run,
    so only folders this project wrote are removed. Returns the damaged files."""
    out = Path(out)
    found = damaged_episodes(out, n_episodes)
    for path, why in found:
        folder = Path(path) if why == "not a folder" else Path(path).parent
        say(f"{path} is damaged ({why}): episode {folder.name.removeprefix('episode_')} runs again")
        if folder.is_dir() and not folder.is_symlink():
            shutil.rmtree(folder)
        else:
            folder.unlink()
    return [p for p, _ in found]


def refuse_folders(prog: str, folders: dict) -> str | None:
    """The experiment scripts' check of their output folders before the first episode: each of
    ``folders`` {option: path} a folder that is (or can be made) writable and a place a run may go;
    the error line ``<prog>: error: ...`` for the first that is not, else None."""
    try:
        for option, path in folders.items():
            out_dir(option, path)
    except UsageError as e:
        return f"{prog}: error: {one_line(e)}"
    return None


def nearest_existing(p: Path) -> Path:
    """The nearest folder of ``p`` or above it that exists (where a missing folder would be created)."""
    p = Path(os.path.abspath(p))
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def out_dir(option: str, path) -> Path:
    """A folder that exists and is writable, or that can be created (nothing is created here), and
    a place a run may go (``run_folder.check_place``: not empty, not the current / home folder
    holding other files)."""
    check_place(option, path)
    p = Path(path)
    if p.is_symlink() and not p.exists():
        fail(option, p, "is a broken symbolic link, expected a folder")
    if p.exists() and not p.is_dir():
        fail(option, p, "is a file, expected a folder (created if missing)")
    if p.is_dir():
        if not os.access(p, os.W_OK | os.X_OK):
            fail(option, p, "folder is not writable")
        return p
    check_creatable(option, p, p, "created")
    return p


def check_creatable(option: str, p: Path, below: Path, verb: str) -> None:
    """Refuses ``p`` when the nearest existing folder of ``below`` (``p`` itself or its parent) is a
    file or not writable: ``p`` could not be ``verb`` ("created", "written") there."""
    anc = nearest_existing(below)
    if not anc.is_dir():
        fail(option, p, f"cannot be {verb}: {anc} is a file")
    if not os.access(anc, os.W_OK | os.X_OK):
        fail(option, p, f"cannot be {verb}: {anc} is not writable")
