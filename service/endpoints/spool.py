"""Large answers handed from a worker to the server through a file in a RAM-backed directory
(`/dev/shm` where there is one), not through the worker's pipe.

Through the pipe a 165 MB `.npy` answer (a 10,000-link plan) is pickled, copied through the
kernel and unpickled: about 0.5 s. Spooled, the worker writes it once and the server streams it
to the client in `CHUNK` pieces. The server chooses the file's name before the job starts and
removes it whatever happens: when the job fails or times out, and as soon as it opens the answer
to stream it (the open file keeps the bytes until the stream ends or is dropped). Files of a
server that was killed are removed when the next one starts (`sweep`).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import uuid
from collections.abc import Iterable, Iterator

#: Answers from this many bytes on are spooled.
SPOOL_FROM = 8 << 20
#: Bytes per piece of a spooled answer streamed to the client.
CHUNK = 1 << 20
PREFIX = "nbar-answer-"


def directory() -> str:
    """`/dev/shm` when it is a writable directory, else the temporary directory."""
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK) else tempfile.gettempdir()


def new_path() -> str:
    """A fresh file name for one answer, owned by this process (its pid is in the name)."""
    return os.path.join(directory(), f"{PREFIX}{os.getpid()}-{uuid.uuid4().hex}")


def write(path: str, parts: Iterable[object]) -> int:
    """Write byte-like `parts` (bytes, memoryviews, C-contiguous arrays), taken one at a time,
    to `path`; their size."""
    size = 0
    with open(path, "wb") as f:
        for part in parts:
            view = memoryview(part).cast("B")  # type: ignore[arg-type]
            f.write(view)
            size += view.nbytes
    return size


def remove(path: str) -> None:
    """Remove the file `path` if it is there (never raises: a leftover is swept later)."""
    with contextlib.suppress(OSError):
        os.unlink(path)


def chunks(path: str) -> Iterator[bytes]:
    """The file's bytes in `CHUNK` pieces. The file is opened and removed from its directory at
    once, so its memory is freed when the reader is done with it, or drops it unread (a client
    that went away)."""
    f = open(path, "rb")  # noqa: SIM115 (closed by the generator below)
    remove(path)

    def pieces() -> Iterator[bytes]:
        with f:
            while piece := f.read(CHUNK):
                yield piece

    return pieces()


def sweep() -> int:
    """Remove spooled answers whose server process is gone; how many were removed."""
    removed = 0
    folder = directory()
    for name in os.listdir(folder):
        if not name.startswith(PREFIX):
            continue
        pid = name[len(PREFIX):].split("-", 1)[0]
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            remove(os.path.join(folder, name))
            removed += 1
        except (ValueError, PermissionError):
            continue
    return removed
