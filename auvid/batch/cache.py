"""Each finished configuration of a batch, kept as it finishes, so that ``auvid batch
--resume`` after a run that was killed (SIGKILL, the out-of-memory killer, a power cut)
redoes only the configurations that had not finished.

An entry is keyed by everything that decides its result (:func:`job_key`): the SHA-256 of
each log and of the config (and of the parameter file a preset law reads), the design
settings and gates with the command line's overrides, whether figures are drawn, and the
auvid version. It is written beside its place and renamed into it, and holds its key and an
HMAC-SHA-256 of key and payload under a secret of this user's (``~/.cache/auvid/cache-key``,
or under the temporary folder where the home cannot be written; made on first use, readable
by the user alone): an entry that is partial, corrupt, of
another key or version, or written by anyone without that secret (a folder restored from
elsewhere, a file planted in ``--out``), is redone, never unpickled. The folder is
``--out``'s ``.auvid-cache``.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import pickle
import secrets
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

from auvid.batch.result import JobResult
from auvid.config.manifest import Job

__all__ = ["CACHE_DIR", "job_key", "load_entry", "store_entry"]

CACHE_DIR = ".auvid-cache"
_MAGIC = b"auvid-batch-cache/2\n"


def _secret() -> bytes | None:
    """This user's key for the cache's HMACs, made on first use: in ``~/.cache/auvid`` (or
    ``$XDG_CACHE_HOME``), else, where the home cannot be written (a CI runner's), in a
    folder of the user's own under the system's temporary folder. None where neither can
    keep it: then nothing is cached, and a resume redoes every configuration."""
    import tempfile

    homes = [Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "auvid"]
    uid = os.getuid() if hasattr(os, "getuid") else 0
    homes.append(Path(tempfile.gettempdir()) / f"auvid-{uid}")
    for base in homes:
        key = _kept_key(base, uid)
        if key is not None:
            return key
    return None


def _kept_key(base: Path, uid: int) -> bytes | None:
    """The 32-byte key in ``base/cache-key``, made there if it is missing; None where the
    folder cannot hold it or is not the user's alone."""
    path = base / "cache-key"
    try:
        base.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = base.stat()
        if hasattr(os, "getuid") and (st.st_uid != uid or st.st_mode & 0o022):
            return None  # another's, or one others may write in: not a secret's place
        data = path.read_bytes() if path.is_file() else b""
        if len(data) == 32:
            return data
        tmp = base / f".cache-key.{os.getpid()}"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(secrets.token_bytes(32))
        try:
            os.link(tmp, path)  # the first writer's key stands; a race reads it
        except FileExistsError:
            pass
        finally:
            tmp.unlink()
        data = path.read_bytes()
        return data if len(data) == 32 else None
    except (OSError, RuntimeError):  # no home, a read-only one
        return None


def _mac(secret: bytes, key: str, payload: bytes) -> bytes:
    return hmac.new(secret, key.encode() + b"\n" + payload, hashlib.sha256).hexdigest().encode()


def _file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as e:  # unreadable now: a key that matches no entry (the run says why)
        return f"unreadable: {e.strerror}"
    return h.hexdigest()


def _plain(value: Any) -> Any:
    """Settings as JSON can hold them, for the key."""
    if is_dataclass(value) and not isinstance(value, type):
        return _plain(asdict(value))
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float | int | str | bool) or value is None:
        return value
    return repr(value)


def _config_files(config: str | None) -> list[str]:
    """The config file and the parameter file its preset law reads (``params =``)."""
    if config is None:
        return []
    files = [config]
    try:
        import tomllib

        table = tomllib.loads(Path(config).read_text(encoding="utf-8"))
        params = (table.get("controller") or {}).get("params")
        if isinstance(params, str):
            files.append(str(Path(config).parent / params))
    except (OSError, ValueError):
        pass  # the run reads it again and says what is wrong
    return files


def job_key(job: Job, plots: bool) -> str:
    """The SHA-256 of everything that decides ``job``'s result (module docstring)."""
    from auvid import __version__

    what = {
        "auvid": __version__,
        "name": job.name,
        "logs": [[str(p), _file_sha256(p)] for p in job.logs],
        "config": [[str(p), _file_sha256(p)] for p in _config_files(job.config)],
        "design": _plain(job.design),
        "gates": _plain(job.gates),
        "plots": plots,
    }
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()


def _entry(folder: Path, job: Job) -> Path:
    # by the configuration's name (plain file names, checked): one entry each, replaced
    return folder / f"{job.name}.pickle"


def store_entry(folder: Path, job: Job, key: str, result: JobResult) -> None:
    """Keep ``result`` (a configuration that ran) under ``key``; a failure to keep it only
    means it is redone on resume."""
    secret = _secret()
    if secret is None:
        return
    try:
        payload = pickle.dumps((key, result), protocol=pickle.HIGHEST_PROTOCOL)
        folder.mkdir(parents=True, exist_ok=True)
        path = _entry(folder, job)
        tmp = path.with_name(path.name + ".auvid-tmp")
        with open(tmp, "wb") as f:
            f.write(_MAGIC + key.encode() + b"\n" + _mac(secret, key, payload) + b"\n" + payload)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        return


def load_entry(folder: Path, job: Job, key: str) -> JobResult | None:
    """The kept result of ``job`` under ``key``; None when there is none, or it is partial,
    corrupt, or was kept under another key (then the configuration runs again)."""
    path = _entry(folder, job)
    secret = _secret()
    try:
        data = path.read_bytes() if secret is not None else b""
    except OSError:
        return None
    if secret is None or not data.startswith(_MAGIC):
        return None
    kept, _, rest = data[len(_MAGIC) :].partition(b"\n")
    digest, _, payload = rest.partition(b"\n")
    if kept != key.encode() or not hmac.compare_digest(digest, _mac(secret, key, payload)):
        return None  # another key, or not written by this user's auvid: never unpickled
    try:
        kept_key, result = pickle.loads(payload)
    except Exception:  # written by another auvid, or damaged past the checksum's notice
        return None
    if kept_key != key or not isinstance(result, JobResult) or result.name != job.name:
        return None
    return result if result.ok else None
