"""Output directories that never lose a user's file.

Every directory auvsid writes holds a manifest, ``.auvsid-manifest.json``, naming the files
it wrote there (exact relative paths, or ``fnmatch`` patterns for streams such as
``runs/part-*.parquet``).  The rules, for every command:

* an ``--out`` that holds one of the command's inputs (the log, the study file) is refused;
* an ``--out`` that holds anything the manifest does not name (a user's file, or any file
  at all in a directory without a manifest) is refused, ``--force`` or not;
* an ``--out`` holding only earlier outputs is replaced with ``--force`` and refused
  without it; only the files the manifest names are ever removed.

New outputs are written into a temporary directory created beside ``--out`` (the same file
system) and swapped in at the end with one ``renameat2(RENAME_EXCHANGE)`` (Linux), so a
process killed at any point leaves either the old outputs or the new ones under ``--out``
(where that call is missing, two renames are used, and a kill between them leaves the old
outputs in ``.NAME.auvsid-old-*``, which :func:`recover` puts back);
where the swap is not available (``--out .``: the working directory cannot be renamed), the
files are staged in ``--out/.auvsid-staging-*``, the staging directory is renamed to
``.auvsid-commit`` (the commit point) and the files are moved into place; a commit cut short
is finished by the next auvsid command that opens the directory (:func:`recover`).
Directories are created with the user's umask (``os.mkdir``), never 0700.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fnmatch
import json
import os
import secrets
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path

from auvsid._validation import InputError

__all__ = ["MANIFEST", "atomic_output_dir", "atomic_write_text", "check_output_dir",
           "claim", "clear_owned", "exchange_dirs", "make_dir", "owned", "read_manifest",
           "recover", "replace_dir"]

MANIFEST = ".auvsid-manifest.json"
_STAGING = ".auvsid-staging-"
_COMMIT = ".auvsid-commit"
#: names auvsid's own machinery leaves in an output directory (always its own)
_OWN = (MANIFEST, f".{MANIFEST}.tmp-*", f"{_STAGING}*", _COMMIT, f"{_COMMIT}/*")


# --------------------------------------------------------------------------- primitives
def make_dir(parent: Path, prefix: str) -> Path:
    """Create a new directory ``parent/prefix<random>`` with the user's umask."""
    parent.mkdir(parents=True, exist_ok=True)
    for _ in range(100):
        p = parent / f"{prefix}{os.getpid()}-{secrets.token_hex(4)}"
        try:
            os.mkdir(p)  # mode 0o777 & ~umask (tempfile.mkdtemp would give 0700)
            return p
        except FileExistsError:
            continue
    raise FileExistsError(f"cannot create a temporary directory in {parent}")


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same directory and
    ``os.replace`` (readers see the old file or the new one, never a part)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def exchange_dirs(a: Path, b: Path) -> bool:
    """Swap two directories atomically (Linux ``renameat2(RENAME_EXCHANGE)``, glibc >= 2.28).

    Returns False where the call is not available or the file system does not support it
    (then nothing was changed)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                   ctypes.c_uint]
    rc = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, f"cannot swap {a} and {b}: {os.strerror(err)}")


def replace_dir(new: Path, dst: Path) -> None:
    """Put directory ``new`` at ``dst`` (atomically if ``dst`` exists and the swap is
    available); the previous ``dst`` is removed afterwards."""
    if not dst.exists():
        os.rename(new, dst)
        return
    if exchange_dirs(new, dst):
        shutil.rmtree(new, ignore_errors=True)  # now holds the old outputs
        return
    old = dst.with_name(f".{dst.name}.auvsid-old-{os.getpid()}-{secrets.token_hex(3)}")
    os.rename(dst, old)
    os.rename(new, dst)
    shutil.rmtree(old, ignore_errors=True)


# --------------------------------------------------------------------------- manifest
def read_manifest(out) -> dict | None:
    """The manifest of ``out`` (None if it has none)."""
    p = Path(out) / MANIFEST
    if not p.is_file():
        return None
    try:
        m = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError(f"{p} is damaged (not JSON); remove it only if the directory "
                         "holds nothing you want to keep") from None
    if not isinstance(m, dict) or not isinstance(m.get("files"), list):
        raise InputError(f"{p} is not an auvsid manifest")
    return m


def owned(manifest: dict | None, rel: str) -> bool:
    """True if the relative path ``rel`` (POSIX separators) is named by ``manifest`` or is
    auvsid's own staging/manifest file."""
    pats = list(_OWN) + list((manifest or {}).get("files", []))
    return any(rel == p or fnmatch.fnmatchcase(rel, p) for p in pats)


def _entries(out: Path) -> Iterator[tuple[str, bool]]:
    """(relative path, is_dir) of everything under ``out``; symlinks are not followed."""
    for root, dirs, files in os.walk(out, followlinks=False):
        r = Path(root)
        for d in dirs:
            p = r / d
            rel = p.relative_to(out).as_posix()
            if p.is_symlink():
                yield rel, False
            elif not any(p.iterdir()):
                yield rel, True
        for f in files:
            yield (r / f).relative_to(out).as_posix(), False


def _foreign(out: Path, manifest: dict | None) -> list[str]:
    """Entries of ``out`` the manifest does not name (an empty directory counts as the
    user's unless a named file could live in it)."""
    bad = []
    for rel, is_dir in _entries(out):
        if is_dir:
            pats = list(_OWN) + list((manifest or {}).get("files", []))
            if not any(p.startswith(f"{rel}/") or fnmatch.fnmatchcase(f"{rel}/", p)
                       for p in pats):
                bad.append(rel + "/")
        elif not owned(manifest, rel):
            bad.append(rel)
    return sorted(bad)


def _write_manifest(directory: Path, command: str, files: Iterable[str],
                    settings=None) -> None:
    from auvsid import __version__

    data = {"auvsid": __version__, "command": command, "files": sorted(set(files)),
            "settings": settings}
    atomic_write_text(directory / MANIFEST, json.dumps(data, indent=1, default=str) + "\n")


def claim(out, command: str, files: Iterable[str], settings=None) -> None:
    """Name ``files`` (paths or patterns relative to ``out``) in its manifest before they
    are written, adding to what it named before; creates ``out`` if needed."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m = read_manifest(out) or {}
    _write_manifest(out, command, [*m.get("files", []), *files],
                    settings if settings is not None else m.get("settings"))


def clear_owned(out) -> None:
    """Remove what the manifest of ``out`` names (and the manifest); nothing else."""
    out = Path(out)
    m = read_manifest(out)
    if m is None:
        return
    for rel, is_dir in sorted(_entries(out), reverse=True):
        if not is_dir and rel != MANIFEST and owned(m, rel):
            (out / rel).unlink()
    for root, _dirs, _files in sorted(os.walk(out), key=lambda w: -len(w[0])):
        if Path(root) != out and not any(Path(root).iterdir()):
            with contextlib.suppress(OSError):
                Path(root).rmdir()
    (out / MANIFEST).unlink()


def recover(out) -> None:
    """Finish an in-place commit cut short, remove staging directories and temporary
    siblings left by a killed process (only auvsid's own, by name and dead pid)."""
    out = Path(out)
    if out.is_dir():
        commit = out / _COMMIT
        if commit.is_dir():
            _roll_forward(out, commit)
        for p in out.glob(f"{_STAGING}*"):
            if not _alive(p.name[len(_STAGING):]):
                shutil.rmtree(p, ignore_errors=True)
        # a manifest being written when the process was killed (its atomic replace never ran)
        for p in out.glob(f".{MANIFEST}.tmp-*"):
            if p.is_file() and not _alive(p.name[len(f".{MANIFEST}.tmp-"):]):
                p.unlink(missing_ok=True)
    parent = out.parent if out.parent.is_dir() else None
    if parent is not None:
        for p in parent.glob(f".{out.name}.auvsid-old-*"):
            if not _alive(p.name.split(".auvsid-old-", 1)[1]):
                if not out.exists():  # killed between the two renames: the old outputs back
                    os.rename(p, out)
                else:
                    shutil.rmtree(p, ignore_errors=True)
        for p in parent.glob(f".{out.name}.auvsid-tmp-*"):
            if not _alive(p.name.split(".auvsid-tmp-", 1)[1]):
                shutil.rmtree(p, ignore_errors=True)


def _alive(tail: str) -> bool:
    try:
        pid = int(tail.split("-", 1)[0])
    except ValueError:
        return True  # not ours: leave it
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _is_cwd_or_above(out: Path) -> bool:
    cwd = Path.cwd().resolve()
    return cwd == out or out in cwd.parents


# --------------------------------------------------------------------------- checks
def _describe(items: list[str]) -> str:
    head = ", ".join(items[:3])
    return head + (f" and {len(items) - 3} more" if len(items) > 3 else "")


def check_output_dir(out, *, force: bool, command: str, inputs: Iterable = (),
                     resume: bool = False, settings=None, compare: bool = True) -> Path:
    """Refuse ``out`` unless auvsid may write there; returns it (unresolved).

    Parameters
    ----------
    out : path-like
    force : bool
        Replace earlier outputs (only files the manifest names).
    command : str
        The command about to write (recorded in the manifest).
    inputs : iterable of path-like
        Files the command reads: ``out`` may not contain any of them.
    resume : bool
        A command that continues its own earlier run (``identify-many``, ``montecarlo``):
        earlier outputs of the same command and the same ``settings`` are accepted without
        ``force``; other settings are refused unless ``force``.
    settings : JSON-able, optional
        What defines the results of a resumable command.
    compare : bool
        Compare ``settings`` with the manifest's (False: the command checks them itself).
    """
    out_p = Path(out)
    if out_p.exists() and not out_p.is_dir():
        raise FileExistsError(f"--out {out_p} exists and is not a directory")
    res = out_p.resolve()
    for i in inputs:
        ip = Path(i).resolve()
        if ip == res or res in ip.parents:
            raise InputError(f"--out {out_p} holds the input {i}; auvsid never writes where "
                             "its inputs are: choose another output directory")
    recover(res)
    if not out_p.exists():
        return out_p
    m = read_manifest(out_p)
    foreign = _foreign(out_p, m)
    if foreign:
        why = ("it has no auvsid manifest" if m is None
               else f"its {MANIFEST} does not name them")
        raise FileExistsError(f"--out {out_p} holds {_describe(foreign)}, which auvsid did "
                              f"not write ({why}); nothing is replaced there, --force or not: "
                              "choose a new or empty directory")
    if m is None or not [r for r, _ in _entries(out_p) if r != MANIFEST]:
        return out_p  # empty (or only an empty manifest)
    if resume and m.get("command") == command:
        if m.get("settings") == settings or force or not compare:
            return out_p
        raise FileExistsError(f"--out {out_p} holds {command} results made with other "
                              f"settings ({_diff(m.get('settings'), settings)}); pass --force "
                              "to replace them, or choose another directory")
    if not force:
        raise FileExistsError(f"--out {out_p} is not empty (outputs of an earlier auvsid "
                              f"{m.get('command', '')} run); pass --force to replace them")
    return out_p


def _diff(old, new) -> str:
    if isinstance(old, dict) and isinstance(new, dict):
        keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        if keys:
            return "; ".join(f"{k} {old.get(k)!r} -> {new.get(k)!r}" for k in keys[:4])
    return f"{old!r} -> {new!r}"


# --------------------------------------------------------------------------- writing
@contextlib.contextmanager
def atomic_output_dir(out, *, force: bool, command: str, inputs: Iterable = (),
                      settings=None) -> Iterator[Path]:
    """Yield a directory to write the outputs into; on success they replace ``out``.

    Checks ``out`` first (:func:`check_output_dir`).  On an exception, nothing is left
    behind and ``out`` is untouched.  See the module docstring for the commit.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_output_dir(root / "run", force=False, command="doc") as tmp:
    ...     _ = (tmp / "a.txt").write_text("x")
    >>> sorted(p.name for p in (root / "run").iterdir())
    ['.auvsid-manifest.json', 'a.txt']
    >>> read_manifest(root / "run")["files"]
    ['a.txt']
    """
    out = check_output_dir(out, force=force, command=command, inputs=inputs)
    res = out.resolve()
    in_place = out.exists() and (_is_cwd_or_above(res) or os.path.ismount(res))
    if in_place:
        tmp = make_dir(res, _STAGING)
    else:
        tmp = make_dir(res.parent, f".{res.name}.auvsid-tmp-")
    try:
        yield tmp
        files = [r for r, is_dir in _entries(tmp) if not is_dir and r != MANIFEST]
        _write_manifest(tmp, command, files, settings)
        # the directory may have changed while we worked: check again before replacing
        check_output_dir(out, force=True, command=command, inputs=inputs)
        if in_place:
            commit = res / _COMMIT
            os.rename(tmp, commit)  # the commit point
            _roll_forward(res, commit)
        else:
            replace_dir(tmp, res)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _roll_forward(out: Path, commit: Path) -> None:
    """Move a committed staging directory's files into ``out``; old outputs the new manifest
    does not name are removed; the manifest is written first as old ∪ new, last as new."""
    new = read_manifest(commit) or {"files": [], "command": "?"}
    old = read_manifest(out) or {"files": []}
    _write_manifest(out, new.get("command", "?"), [*old["files"], *new["files"]],
                    new.get("settings"))
    for rel in new["files"]:
        src = commit / rel
        if src.exists():
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, out / rel)
    for rel, is_dir in _entries(out):
        if not is_dir and owned(old, rel) and not owned(new, rel) and not rel.startswith(
                (_COMMIT, _STAGING)) and rel != MANIFEST:
            (out / rel).unlink()
    os.replace(commit / MANIFEST, out / MANIFEST)
    shutil.rmtree(commit, ignore_errors=True)
