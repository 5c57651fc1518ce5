"""A file system's refusal to take output (full, read-only, no permission): the user's environment.

Such an ``OSError`` is not a bug of cogmech: a run that meets it ends with status
"failed" and the reason, and the command says in one line which path it could not
write (exit status 2).
"""

from __future__ import annotations

import errno

# full disk or quota, a file too large (RLIMIT_FSIZE), read-only, no permission, a directory where a file goes
STORAGE_ERRNOS = frozenset(
    {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM, errno.EISDIR, errno.ENOTDIR}
)


def storage_problem(error: BaseException) -> str | None:
    """``cannot write PATH: REASON`` for a file system's refusal, None for any other error."""
    if not isinstance(error, OSError) or error.errno not in STORAGE_ERRNOS:
        return None
    path = error.filename if error.filename is not None else "the output"
    return f"cannot write {path}: {error.strerror or error}"
