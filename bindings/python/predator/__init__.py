"""Write a predator stage in Python.

`predator._generated` (written by `predator codegen python` from the Rust crate
predator-messages, never by hand) holds a ctypes class of every payload with the type name
iceoryx2 checks, every topic (`CNN_OUTPUT`, `DVS_EVENTS`, ...) with its payload, header and
service settings, the event service's settings and event ids, and the constants. `Stage` opens
the instance the launcher started this process in and its ports; see `predator.stage`.
"""

from ._generated import *  # noqa: F401,F403
from .stage import Input, Output, Stage, StageError, now_host_ns  # noqa: F401
