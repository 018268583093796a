"""Where the control socket lives and who may use it (docs/api.md): the one rule the daemon and
``iaac ctl`` both apply, so they agree on the path and neither talks to another user's socket."""

from __future__ import annotations

from iaac.errors import UnsafeSocketError

__all__ = ["UnsafeSocketError", "default_socket_path", "socket_path", "trusted_uids", "uid_label"]


def socket_path(setting: str) -> str | None:
    """The socket to serve on for ``api.socket`` = ``setting``: ``"auto"`` is
    :func:`default_socket_path` (its directory created if need be), ``""`` no API, else the
    path. Raises :class:`UnsafeSocketError` when the default directory is not safe."""
    if setting == "auto":
        return default_socket_path(create=True)
    return setting or None


def uid_label(uid: int) -> str:
    """``uid 1000 (alice)`` — a uid as the socket messages name it."""
    import pwd

    try:
        return f"uid {uid} ({pwd.getpwuid(uid).pw_name})"
    except KeyError:
        return f"uid {uid}"


def trusted_uids() -> tuple[int, ...]:
    """Who may own a control socket or serve on it, for this process: itself and root."""
    import os

    return tuple(dict.fromkeys((os.geteuid(), 0)))


def default_socket_path(create: bool = False) -> str:
    """The control socket's default path, for the daemon and ``iaac ctl`` alike (docs/api.md).

    ``$IAAC_SOCKET`` if set; else ``$XDG_RUNTIME_DIR/iaac.sock`` when that is a directory owned
    by this user and writable by nobody else; else ``iaac.sock`` in ``$TMPDIR/iaac-<uid>``
    (``/tmp`` without TMPDIR): a directory that must be this user's, mode 0700, and no link.
    ``create`` (the daemon) makes it so when it does not exist (``mkdir`` fails when it does:
    nobody else's directory is ever taken over); ``iaac ctl`` only checks it.

    Raises:
        UnsafeSocketError: that directory exists and is not as required, or cannot be made.
    """
    import contextlib
    import os
    import stat

    env = os.environ.get("IAAC_SOCKET")
    if env:
        return env
    uid = os.geteuid()
    run = os.environ.get("XDG_RUNTIME_DIR")
    if run:
        try:
            st = os.stat(run)
        except OSError:
            st = None
        if (
            st is not None
            and stat.S_ISDIR(st.st_mode)
            and st.st_uid == uid
            and not st.st_mode & 0o022
        ):
            return os.path.join(run, "iaac.sock")
    directory = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"iaac-{uid}")
    if create:
        try:
            os.mkdir(directory, 0o700)
        except FileExistsError:
            pass
        except OSError as exc:
            raise UnsafeSocketError(
                f"{directory}: cannot create the socket directory: "
                f"{exc.strerror or exc}; required: a directory owned by "
                f"{uid_label(uid)} with mode 0700"
            ) from exc
        else:
            # The umask may have taken bits off 0700: restored without following a link (a
            # directory replaced meanwhile fails the check below).
            with contextlib.suppress(OSError):
                fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
                try:
                    os.fchmod(fd, 0o700)
                finally:
                    os.close(fd)
    try:
        st = os.lstat(directory)
    except FileNotFoundError:
        return os.path.join(directory, "iaac.sock")  # no daemon there (iaac ctl says so)
    mode = stat.S_IMODE(st.st_mode)
    if not (stat.S_ISDIR(st.st_mode) and st.st_uid == uid and mode == 0o700):
        kind = (
            "a symbolic link"
            if stat.S_ISLNK(st.st_mode)
            else "a directory"
            if stat.S_ISDIR(st.st_mode)
            else "not a directory"
        )
        raise UnsafeSocketError(
            f"{directory} is {kind} owned by {uid_label(st.st_uid)} with mode {mode:04o}; "
            f"required: a directory (not a link) owned by {uid_label(uid)} with mode 0700 "
            "(remove it, or give a socket path with $IAAC_SOCKET or --socket)"
        )
    return os.path.join(directory, "iaac.sock")
