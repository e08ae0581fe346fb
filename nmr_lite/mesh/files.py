"""Writing files safely: atomic writes, temporary files of killed runs, and results folders.

Every file the package writes goes through :func:`atomic_write`: a temporary
file beside it, then a rename, so an interruption leaves the old file or the
new one. :func:`stale_temporaries` finds the temporary files of killed runs,
:func:`claim_output_folder` refuses, before any work, a results folder that
holds earlier results. Nothing here knows about meshes: their formats and
output names are :mod:`nmr_lite.mesh.io`'s.
"""

import errno
import glob
import hashlib
import os
import secrets
import socket
from pathlib import Path

from nmr_lite.arguments import ArgumentError, check_bool, check_path


class WriteError(OSError):
    """A file that could not be written; the message names the file and the system's reason.

    An ``OSError`` with the system's ``errno`` (``errno.EFBIG`` for a file too
    large, ``errno.EEXIST`` for a name another writer claimed), printed by
    ``nmr-lite`` as one ``nmr-lite: error:`` line. :func:`atomic_write` raises it.

    Examples
    --------
    >>> str(WriteError(errno.EFBIG, "out.obj: could not be written (File too large)"))
    'out.obj: could not be written (File too large)'
    """

    def __str__(self):
        return str(self.strerror)


NAME_MAX = 255
"""The longest file name, in bytes, of the common file systems (ext4, XFS, APFS, NTFS)."""


def _temporary_prefix(path):
    """The start of every temporary name of ``path``: its own name, or a digest of it where that is too long."""
    name = path.name
    if len(os.fsencode(f".{name}.{os.getpid()}@{socket.gethostname()}.01234567.tmp")) > NAME_MAX:
        name = "nmr-" + hashlib.sha256(os.fsencode(name)).hexdigest()[:16]  # a legal long name still gets written
    return f".{name}."


def temporary_name(path):
    """A hidden name (Path) beside ``path`` that says which process on which machine writes it.

    Within :data:`NAME_MAX` bytes for any name that is: a long name is replaced by a digest of it.

    Examples
    --------
    >>> temporary_name(Path("out/a.obj")).name.startswith(".a.obj."), temporary_name(Path("a.obj")).suffix
    (True, '.tmp')
    >>> len(temporary_name(Path("a" * 251 + ".obj")).name) <= NAME_MAX
    True
    """
    path = Path(path)
    return path.parent / f"{_temporary_prefix(path)}{os.getpid()}@{socket.gethostname()}.{secrets.token_hex(4)}.tmp"


def _running(pid):
    """Whether a process with this id runs on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def stale_temporaries(path):
    """Temporary files of earlier writes of ``path`` whose writer was killed (its process has ended).

    :func:`atomic_write` names each temporary file after its process and
    machine (``.NAME.PID@HOST.XXXXXXXX.tmp``); one whose process has ended on
    this machine was left by an interrupted run (SIGKILL, power loss) and will
    never be renamed. Files of other machines, and of processes that
    still run, are not listed. :func:`atomic_write`
    removes them before it writes ``path``.

    Parameters
    ----------
    path : str or Path
        The file the temporary files were for.

    Returns
    -------
    list of Path

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "out.obj"
    >>> dead = path.parent / f".out.obj.{2**22 + 1}@{socket.gethostname()}.0123abcd.tmp"  # no such process id
    >>> _ = dead.write_bytes(b"half a mesh")
    >>> [p.name == dead.name for p in stale_temporaries(path)]
    [True]
    """
    path = Path(path)
    prefix, host, stale = _temporary_prefix(path), socket.gethostname(), []
    for tmp in sorted(path.parent.glob(f"{glob.escape(prefix)}*.tmp")):
        owner = tmp.name[len(prefix):-len(".tmp")].rsplit(".", 1)[0]
        pid, _, where = owner.partition("@")
        if where == host and pid.isdigit() and not _running(int(pid)):
            stale.append(tmp)
    return stale


def _claim(tmp, path):
    """Give the finished file ``tmp`` the name ``path`` only if no file has it; False if one has."""
    try:
        os.link(tmp, path)  # atomic: fails if the name exists
    except FileExistsError:
        return False
    except OSError:  # a file system without hard links: claim the name with an empty file, then fill it
        try:
            os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            return False
        os.replace(tmp, path)
    return True


def atomic_write(path, data, overwrite=True):
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    An interruption at any point leaves either the old file or the new one,
    never a partial one. The folder is created. The file gets the mode the
    user's umask gives a new file (0644 under umask 022), as other tools'
    files do. A temporary file that an earlier, killed write of ``path`` left
    behind (:func:`stale_temporaries`) is removed first; one of a write still
    running is left alone. With ``overwrite=False`` the name is claimed by
    exclusive creation (a hard link of the finished temporary file): of
    writers racing for one new name, exactly one succeeds.

    :func:`nmr_lite.mesh.io.save_mesh`, the checkpoints, the training pairs, the training history
    and the benchmark's reports are written through it.

    Parameters
    ----------
    path : str or Path
    data : bytes
    overwrite : bool
        Replace a file already at ``path`` (default); with False, refuse.

    Raises
    ------
    WriteError
        Naming ``path`` and the system's reason (no space, file too large,
        permission), or that ``path`` exists and ``overwrite`` is False;
        nothing is left behind.

    Examples
    --------
    >>> import stat, tempfile
    >>> path = Path(tempfile.mkdtemp()) / "a" / "b.txt"
    >>> atomic_write(path, b"hello")
    >>> umask = os.umask(0); _ = os.umask(umask)  # read the user's umask
    >>> path.read_bytes(), stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    (b'hello', True)
    >>> atomic_write(path, b"again", overwrite=False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.files.WriteError: .../a/b.txt: already exists; nothing was replaced ...
    """
    path = check_path("path", path)
    overwrite = check_bool("overwrite", overwrite)
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ArgumentError(f"data must be bytes, got {type(data).__name__}")
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        for stale in stale_temporaries(path):
            stale.unlink(missing_ok=True)
        tmp = temporary_name(path)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # the umask applies, as to any new file
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if overwrite:
            os.replace(tmp, path)
        elif not _claim(tmp, path):
            raise WriteError(errno.EEXIST, f"{path}: already exists; nothing was replaced (another run may have "
                                           "written it meanwhile): pass --overwrite (overwrite=True) to replace it")
    except WriteError:
        raise
    except OSError as exc:
        raise WriteError(exc.errno, f"{path}: could not be written ({exc.strerror or exc})") from exc
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)


def claim_output_folder(folder, patterns, overwrite):
    """Refuse to mix new results with earlier ones in ``folder``; with ``overwrite``, remove the earlier ones.

    :func:`nmr_lite.data.pairs.make_training_set` and
    :func:`nmr_lite.data.datasets.make_data_small` call it.

    Parameters
    ----------
    folder : str or Path
    patterns : sequence of str
        Glob patterns (relative to ``folder``) of what a run writes, e.g. ``["*.npz"]``.
    overwrite : bool

    Raises
    ------
    WriteError
        Naming what would be replaced (``errno.EEXIST``), when something matches and
        ``overwrite`` is False; for a ``folder`` that is a file (``ENOTDIR``), or one
        that cannot be written (``EACCES``).

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "old.npz").write_bytes(b"")
    >>> claim_output_folder(folder, ["*.npz"], overwrite=False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.files.WriteError: ...: already holds 1 file(s) this would replace (old.npz); pass --overwrite ...
    """
    folder = check_path("folder", folder)
    if folder.exists() and not folder.is_dir():
        raise WriteError(errno.ENOTDIR, f"{folder}: is a file, not a folder; give a folder for the results")
    parent = folder.resolve()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise WriteError(errno.EACCES, f"{folder}: cannot write in {parent}")
    found = sorted(p for pattern in patterns for p in folder.glob(pattern) if p.is_file())
    if not found:
        return
    if not overwrite:
        names = ", ".join(str(p.relative_to(folder)) for p in found[:5]) + (", ..." if len(found) > 5 else "")
        raise WriteError(errno.EEXIST, f"{folder}: already holds {len(found)} file(s) this would replace ({names}); "
                         "pass --overwrite (overwrite=True) to replace them")
    for p in found:
        p.unlink()
