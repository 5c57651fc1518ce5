"""FMU and SSP archives, extracted once per run into a private directory, removed when it exits.

An FMU is someone else's zip file. Extraction refuses entries with an absolute path, a
``..`` segment or a symbolic link, an archive that would unpack to more than ``limit``
bytes, and one that inflates more than a real FMU ever does (``MAX_COMPRESSION_RATIO``
over the whole archive, ``COGMECH_MAX_COMPRESSION_RATIO`` raises it): the sizes its
directory declares are added up before anything is written, and the bytes written are
counted too, in case the directory lies. Each process extracts under a directory of its
own (mode 0700, named after its pid) in the user's temporary directory; one left behind
by a process that died is removed when the next one starts. A worker process started by
``multiprocessing`` uses its parent's copy when the parent has one (the seeds of a run
share one extraction); any other process extracts its own.

Messages name a file inside an extracted archive as ``demo.ssp!resources/x.fmu``
(``shown``), not by the temporary directory that is gone when the process ends.
"""

from __future__ import annotations

import atexit
import hashlib
import multiprocessing
import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

DEFAULT_LIMIT = 4 * 2**30  # bytes unpacked per FMU: far above any structural FMU, far below a zip bomb
# unpacked : packed over a whole archive. Shared libraries deflate 2-5:1, model descriptions 10-50:1;
# a zip bomb 1000:1. Below RATIO_FLOOR unpacked bytes the ratio is not checked (a tiny archive is no bomb).
MAX_COMPRESSION_RATIO = 200.0
RATIO_FLOOR = 16 * 2**20
CHUNK = 2**20

_extracted: dict[tuple[str, float], str] = {}  # (archive path, mtime) -> unzip directory
_origins: dict[str, str] = {}  # unzip directory -> the archive as named, for messages


class FMUArchiveError(ValueError):
    """An FMU archive that cannot be extracted safely; the message names the file and the entry."""


def unzip_directory(path: Path, limit: int = DEFAULT_LIMIT, kind: str = "FMU") -> str:
    """The archive's extracted directory, shared by all its instances in this process and its workers.

    ``kind`` (FMU, SSP) is what messages call the archive.
    """
    path = Path(path)
    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _extracted:
        name = _directory_name(path)
        inherited = _parent_copy(name)
        if inherited is not None:
            _extracted[key] = str(inherited)
        else:
            own = process_directory()
            partial = Path(tempfile.mkdtemp(prefix=f".{path.stem}-", dir=own))
            try:
                extract(path, partial, limit, kind)
                final = own / name
                if final.is_dir():  # made by this process before its cache was cleared
                    shutil.rmtree(partial)
                else:
                    os.rename(partial, final)  # whole or absent: a worker never sees half an extraction
            except BaseException:
                shutil.rmtree(partial, ignore_errors=True)
                raise
            _extracted[key] = str(final)
        _origins[_extracted[key]] = shown(path)
    return _extracted[key]


def shown(path: str | Path) -> str:
    """``path`` as messages name it: a file of an extracted archive as ``archive!inner/path``."""
    text = str(path)
    for directory, origin in _origins.items():
        if text.startswith(directory + os.sep):
            return f"{origin}!{text[len(directory) + 1 :]}"
    return text


def _directory_name(path: Path) -> str:
    """The same in every process for the same archive file (its path, size and mtime)."""
    status = path.stat()
    identity = f"{path.resolve()}\0{status.st_size}\0{status.st_mtime_ns}".encode()
    return f"{path.stem}-{hashlib.sha256(identity).hexdigest()[:16]}"


def _parent_copy(name: str) -> Path | None:
    """The extraction the parent of this worker process made, if it made one."""
    parent = multiprocessing.parent_process()
    if parent is None or parent.pid is None:
        return None
    candidate = _root() / f"pid-{parent.pid}" / name
    return candidate if candidate.is_dir() else None


def check(path: Path, model_identifier: str, fmi_version: str = "2.0", limit: int = DEFAULT_LIMIT) -> None:
    """Refuse, before anything runs, an archive that ``extract`` would refuse or that cannot run here.

    The model identifier names the shared library (``binaries/<platform>/<id>.so``): it must
    be a plain C identifier, so that no library outside the FMU is loaded, and the archive
    must carry one for this platform.
    """

    if not model_identifier.isidentifier() or not model_identifier.isascii():
        raise FMUArchiveError(
            f"{shown(path)}: modelIdentifier {model_identifier!r} is not a plain C identifier; refused"
        )
    with _opened(path, "FMU") as archive:
        entries = _checked_entries(path, archive, limit, "FMU")
    library = library_name(model_identifier, fmi_version)
    platform = library.split("/")[1]
    names = {entry.filename for entry in entries}
    if library not in names:
        carried = sorted({name.split("/")[1] for name in names if name.startswith("binaries/") and name.count("/") > 1})
        raise FMUArchiveError(
            f"{shown(path)}: no binary for this platform ({library} is missing; the FMU carries "
            f"{', '.join(carried) or 'no binaries'}); rebuild or re-export it for {platform}"
        )


def library_name(model_identifier: str, fmi_version: str) -> str:
    """The archive path of the FMU's shared library for this platform."""
    import fmpy

    platform = fmpy.platform_tuple if fmi_version.startswith("3") else fmpy.platform  # x86_64-linux, linux64
    return f"binaries/{platform}/{model_identifier}{fmpy.sharedLibraryExtension}"


def extract(path: Path, target: Path, limit: int = DEFAULT_LIMIT, kind: str = "FMU") -> None:
    """Unpack the archive at ``path`` into ``target``, or ``FMUArchiveError`` naming what is wrong."""
    with _opened(path, kind) as archive:
        entries = _checked_entries(path, archive, limit, kind)
        packed = sum(entry.compress_size for entry in entries)
        allowed = min(limit, max(RATIO_FLOOR, int(max_compression_ratio() * packed)))
        written = 0
        for entry in entries:
            destination = target.joinpath(*PurePosixPath(entry.filename).parts)
            if entry.is_dir():
                destination.mkdir(parents=True, exist_ok=True)
                continue
            destination.parent.mkdir(parents=True, exist_ok=True)
            with archive.open(entry) as source, open(destination, "wb") as sink:
                while chunk := source.read(CHUNK):
                    written += len(chunk)
                    if written > allowed:  # the directory understated the sizes
                        raise FMUArchiveError(
                            f"{shown(path)}: unpacks to more than the {kind}'s directory declares "
                            f"(over {allowed / 2**20:.0f} MiB); refused"
                            if allowed < limit
                            else f"{shown(path)}: unpacks to more than the limit of {limit / 2**20:.0f} MiB"
                        )
                    sink.write(chunk)


def max_compression_ratio() -> float:
    """The largest unpacked : packed ratio an archive may have (``COGMECH_MAX_COMPRESSION_RATIO``)."""
    chosen = os.environ.get("COGMECH_MAX_COMPRESSION_RATIO", "")
    try:
        return float(chosen) if chosen.strip() else MAX_COMPRESSION_RATIO
    except ValueError:
        raise FMUArchiveError(
            f"COGMECH_MAX_COMPRESSION_RATIO={chosen!r} is not a number (the default is {MAX_COMPRESSION_RATIO:g})"
        ) from None


def _opened(path: Path, kind: str) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as error:
        raise FMUArchiveError(f"{shown(path)}: not a readable {kind} archive ({error})") from None


def _checked_entries(path: Path, archive: zipfile.ZipFile, limit: int, kind: str) -> list[zipfile.ZipInfo]:
    """The archive's entries, each a plain relative file or folder, declaring ``limit`` bytes at most
    and inflating by ``max_compression_ratio()`` at most."""
    entries = archive.infolist()
    for entry in entries:
        _check_entry(path, entry, kind)
    declared = sum(entry.file_size for entry in entries)
    if declared > limit:
        raise FMUArchiveError(
            f"{shown(path)}: unpacks to {declared / 2**20:.0f} MiB, more than the limit of {limit / 2**20:.0f} MiB"
        )
    packed = max(1, sum(entry.compress_size for entry in entries))
    ratio, allowed = declared / packed, max_compression_ratio()
    if declared > RATIO_FLOOR and ratio > allowed:
        raise FMUArchiveError(
            f"{shown(path)}: {packed / 2**20:.1f} MiB that unpack to {declared / 2**20:.0f} MiB ({ratio:.0f}:1); "
            f"no real {kind} compresses beyond {allowed:g}:1, refused as a zip bomb "
            "(COGMECH_MAX_COMPRESSION_RATIO raises the ratio)"
        )
    return entries


def _check_entry(path: Path, entry: zipfile.ZipInfo, kind: str) -> None:
    name = entry.filename
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if name.startswith(("/", "\\")) or (parts and ":" in parts[0]):
        raise FMUArchiveError(f"{shown(path)}: entry {name!r} has an absolute path; refused")
    if ".." in parts:
        raise FMUArchiveError(f"{shown(path)}: entry {name!r} leads outside the {kind} ('..'); refused")
    if stat.S_ISLNK(entry.external_attr >> 16):
        raise FMUArchiveError(f"{shown(path)}: entry {name!r} is a symbolic link; refused")


def _root() -> Path:
    return Path(tempfile.gettempdir()) / f"cogmech-{os.getuid()}"


_own: Path | None = None


def process_directory() -> Path:
    """This process's private extraction directory, made on first use (stale ones removed then)."""
    global _own
    if _own is None or _own.name != f"pid-{os.getpid()}":  # a forked child makes its own
        root = _root()
        root.mkdir(mode=0o700, exist_ok=True)
        if root.stat().st_uid != os.getuid() or root.stat().st_mode & 0o077:
            raise FMUArchiveError(f"{root}: not private to this user; remove it, cogmech extracts FMUs there")
        remove_stale(root)
        _own = root / f"pid-{os.getpid()}"
        _own.mkdir(mode=0o700, exist_ok=True)
        _extracted.clear()
        atexit.register(remove_directory_of, os.getpid())
    return _own


def remove_directory_of(pid: int) -> None:
    """Remove the extraction directory of process ``pid`` (this one at exit, or a worker that died)."""
    shutil.rmtree(_root() / f"pid-{pid}", ignore_errors=True)


def remove_stale(root: Path) -> None:
    for directory in root.glob("pid-*"):
        try:
            pid = int(directory.name.removeprefix("pid-"))
            os.kill(pid, 0)
        except ValueError:
            continue
        except ProcessLookupError:
            shutil.rmtree(directory, ignore_errors=True)
        except PermissionError:  # alive, another user's (the root is per user, so rare)
            continue
