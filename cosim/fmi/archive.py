"""FMU archives, extracted once per process into a private directory, removed when it exits.

An FMU is someone else's zip file. Extraction refuses entries with an absolute path, a
``..`` segment or a symbolic link, and an archive that would unpack to more than ``limit``
bytes: the sizes its directory declares are added up before anything is written, and the
bytes written are counted too, in case the directory lies. Each process extracts under a
directory of its own (mode 0700, named after its pid) in the user's temporary directory;
one left behind by a process that died is removed when the next one starts.
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

DEFAULT_LIMIT = 4 * 2**30  # bytes unpacked per FMU: far above any structural FMU, far below a zip bomb
CHUNK = 2**20

_extracted: dict[tuple[str, float], str] = {}  # (FMU path, mtime) -> unzip directory


class FMUArchiveError(ValueError):
    """An FMU archive that cannot be extracted safely; the message names the file and the entry."""


def unzip_directory(path: Path, limit: int = DEFAULT_LIMIT) -> str:
    """The FMU's extracted directory, shared by all its instances in this process."""
    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _extracted:
        target = Path(tempfile.mkdtemp(prefix=f"{path.stem}-", dir=process_directory()))
        try:
            extract(path, target, limit)
        except BaseException:
            shutil.rmtree(target, ignore_errors=True)
            raise
        _extracted[key] = str(target)
    return _extracted[key]


def check(path: Path, model_identifier: str, fmi_version: str = "2.0", limit: int = DEFAULT_LIMIT) -> None:
    """Refuse, before anything runs, an archive that ``extract`` would refuse or that cannot run here.

    The model identifier names the shared library (``binaries/<platform>/<id>.so``): it must
    be a plain C identifier, so that no library outside the FMU is loaded, and the archive
    must carry one for this platform.
    """

    if not model_identifier.isidentifier() or not model_identifier.isascii():
        raise FMUArchiveError(f"{path}: modelIdentifier {model_identifier!r} is not a plain C identifier; refused")
    with _opened(path) as archive:
        entries = _checked_entries(path, archive, limit)
    library = library_name(model_identifier, fmi_version)
    platform = library.split("/")[1]
    names = {entry.filename for entry in entries}
    if library not in names:
        carried = sorted({name.split("/")[1] for name in names if name.startswith("binaries/") and name.count("/") > 1})
        raise FMUArchiveError(
            f"{path}: no binary for this platform ({library} is missing; the FMU carries "
            f"{', '.join(carried) or 'no binaries'}); rebuild or re-export it for {platform}"
        )


def library_name(model_identifier: str, fmi_version: str) -> str:
    """The archive path of the FMU's shared library for this platform."""
    import fmpy

    platform = fmpy.platform_tuple if fmi_version.startswith("3") else fmpy.platform  # x86_64-linux, linux64
    return f"binaries/{platform}/{model_identifier}{fmpy.sharedLibraryExtension}"


def extract(path: Path, target: Path, limit: int = DEFAULT_LIMIT) -> None:
    """Unpack the archive at ``path`` into ``target``, or ``FMUArchiveError`` naming what is wrong."""
    with _opened(path) as archive:
        entries = _checked_entries(path, archive, limit)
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
                    if written > limit:
                        raise FMUArchiveError(f"{path}: unpacks to more than the limit of {limit / 2**20:.0f} MiB")
                    sink.write(chunk)


def _opened(path: Path) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as error:
        raise FMUArchiveError(f"{path}: not a readable FMU archive ({error})") from None


def _checked_entries(path: Path, archive: zipfile.ZipFile, limit: int) -> list[zipfile.ZipInfo]:
    """The archive's entries, each a plain relative file or folder, declaring ``limit`` bytes at most."""
    entries = archive.infolist()
    for entry in entries:
        _check_entry(path, entry)
    declared = sum(entry.file_size for entry in entries)
    if declared > limit:
        raise FMUArchiveError(
            f"{path}: unpacks to {declared / 2**20:.0f} MiB, more than the limit of {limit / 2**20:.0f} MiB"
        )
    return entries


def _check_entry(path: Path, entry: zipfile.ZipInfo) -> None:
    name = entry.filename
    parts = PurePosixPath(name.replace("\\", "/")).parts
    if name.startswith(("/", "\\")) or (parts and ":" in parts[0]):
        raise FMUArchiveError(f"{path}: entry {name!r} has an absolute path; refused")
    if ".." in parts:
        raise FMUArchiveError(f"{path}: entry {name!r} leads outside the FMU ('..'); refused")
    if stat.S_ISLNK(entry.external_attr >> 16):
        raise FMUArchiveError(f"{path}: entry {name!r} is a symbolic link; refused")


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
