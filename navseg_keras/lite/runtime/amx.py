"""Keep XNNPACK off Intel AMX in this process: its int8 AMX kernels are slow on narrow layers.

On x86 CPUs with AMX (Intel Sapphire Rapids and later) XNNPACK runs int8 convolutions on AMX
tiles 64 output channels wide, so a layer with 4, 13 or 16 output channels costs as much as one
with 64. This network's high-resolution layers are that narrow: with AMX its int8 export is no
faster than fp32 (bench/latency.py). Without AMX XNNPACK takes its AVX512-VNNI kernels, 16
channels wide, and gives bit-identical outputs.

XNNPACK asks Linux for AMX permission (``arch_prctl(ARCH_REQ_XCOMP_PERM)``) once per process,
when the first model is loaded, and falls back when refused. :func:`deny_amx` installs a seccomp
filter that refuses that one request; it must run before the first LiteRT interpreter, and it
lasts for the life of the process (seccomp needs ``no_new_privs``: this process and its children
can no longer gain privileges through setuid programs). Setting ``NAVSEG_NO_AMX=1`` makes
:mod:`navseg_keras.lite.runtime` call it before its first model, in this process and in children.
TensorFlow-free, like the runtime.
"""

import ctypes
import os
import platform
import sys

from navseg_keras.lite.core.errors import UserError

ENV_VAR = "NAVSEG_NO_AMX"

_SYS_ARCH_PRCTL = 158  # x86-64
_ARCH_REQ_XCOMP_PERM = 0x1023
_PR_SET_NO_NEW_PRIVS, _PR_SET_SECCOMP, _SECCOMP_MODE_FILTER = 38, 22, 2
_SECCOMP_RET_ALLOW, _SECCOMP_RET_ERRNO, _EPERM = 0x7FFF0000, 0x00050000, 1
_AUDIT_ARCH_X86_64 = 0xC000003E

_state = {"denied": False, "litert_started": False}


class AmxError(UserError, RuntimeError):
    """AMX could not be refused (wrong platform, too late in the process, or seccomp refused)."""


class _SockFilter(ctypes.Structure):
    _fields_ = [("code", ctypes.c_uint16), ("jt", ctypes.c_uint8), ("jf", ctypes.c_uint8), ("k", ctypes.c_uint32)]


class _SockFprog(ctypes.Structure):
    _fields_ = [("len", ctypes.c_uint16), ("filter", ctypes.POINTER(_SockFilter))]


def _is_linux_x86_64():
    return sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")


def has_amx():
    """Whether this CPU reports AMX int8 (Linux /proc/cpuinfo; False elsewhere)."""
    from navseg_keras.lite.core.machine import cpu_flags

    return _is_linux_x86_64() and "amx_int8" in cpu_flags()


def amx_denied():
    """Whether :func:`deny_amx` has run in this process."""
    return _state["denied"]


def amx_state():
    """One word for reports: ``denied``, ``used`` (the CPU has AMX and XNNPACK may take it) or ``absent``."""
    if amx_denied():
        return "denied"
    return "used" if has_amx() else "absent"


def _filter_program():
    """Classic BPF: on x86-64, arch_prctl(ARCH_REQ_XCOMP_PERM, ...) fails with EPERM; all else runs."""
    load_word, jump_eq, ret = 0x20, 0x15, 0x06  # BPF_LD|BPF_W|BPF_ABS, BPF_JMP|BPF_JEQ|BPF_K, BPF_RET|BPF_K
    program = [
        _SockFilter(load_word, 0, 0, 4),  # seccomp_data.arch
        _SockFilter(jump_eq, 0, 5, _AUDIT_ARCH_X86_64),
        _SockFilter(load_word, 0, 0, 0),  # seccomp_data.nr
        _SockFilter(jump_eq, 0, 3, _SYS_ARCH_PRCTL),
        _SockFilter(load_word, 0, 0, 16),  # low word of seccomp_data.args[0]
        _SockFilter(jump_eq, 0, 1, _ARCH_REQ_XCOMP_PERM),
        _SockFilter(ret, 0, 0, _SECCOMP_RET_ERRNO | _EPERM),
        _SockFilter(ret, 0, 0, _SECCOMP_RET_ALLOW),
    ]
    return (_SockFilter * len(program))(*program)


def deny_amx():
    """Refuses AMX to XNNPACK for the rest of this process. Idempotent.

    Raises:
        AmxError: not Linux x86-64, a LiteRT model was already loaded in this process
            (XNNPACK has chosen its kernels), or the kernel refused the seccomp filter.
    """
    if _state["denied"]:
        return
    if not _is_linux_x86_64():
        raise AmxError(f"--no-amx / {ENV_VAR} needs Linux on x86-64 (this is {sys.platform} "
                       f"{platform.machine()}); AMX exists only there, so leave it unset")
    if _state["litert_started"]:
        raise AmxError("AMX must be refused before the first LiteRT model is loaded in this process "
                       "(XNNPACK picks its kernels once): call deny_amx() or set NAVSEG_NO_AMX=1 first")
    libc = ctypes.CDLL(None, use_errno=True)
    program = _filter_program()
    fprog = _SockFprog(len(program), program)
    if (libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0
            or libc.prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, ctypes.byref(fprog), 0, 0) != 0):
        raise AmxError(f"the kernel refused the seccomp filter that keeps XNNPACK off AMX "
                       f"({os.strerror(ctypes.get_errno())}); run without --no-amx / {ENV_VAR}")
    _state["denied"] = True


def before_first_interpreter():
    """Called by the runtime before it creates a LiteRT interpreter: applies NAVSEG_NO_AMX=1."""
    if os.environ.get(ENV_VAR, "") not in ("", "0"):
        deny_amx()  # idempotent
    _state["litert_started"] = True
