"""Checkpoint files that hold data only: nothing in a file is ever executed, imported or unpickled.

A checkpoint (format ``mesofoam-checkpoint``, version 2) is a zip archive of uncompressed members, which
``numpy.load(FILE, allow_pickle=False)`` also opens:

    arrays/N.npy   the state's arrays, numpy's .npy format (object arrays are neither written nor read)
    state.json     {"types": [class names], "tree": the state}
    header.json    {"format", "version", "kind", "fingerprint", "count", "mesofoam_version",
                    "sha256": {member: the SHA-256 of its bytes, for every other member}}

The header comes last: it holds the checksums of the payload, computed as the payload is streamed into
the file (no copy of a state in memory); the zip's CRC-32 guards every member, the header included.

The tree is JSON (big integers included, e.g. RNG states). What JSON lacks is a tagged object, whose
keys are exactly those shown (a tag's keys start with ``$``):

    {"$tuple": [...]}, {"$set": [...]}, {"$frozenset": [...]}
    {"$dict": [[key, value], ...]}          a dict whose keys are not all strings (or start with $)
    {"$float": "nan" | "inf" | "-inf"}
    {"$scalar": dtype, "hex": bytes}        a numpy scalar (bool, int, uint, float, complex), exactly
    {"$bytes": hex}
    {"$array": N}                           member arrays/N.npy
    {"$sparse": "csc_matrix" | "csr_matrix" | "csc_array" | "csr_array", "shape", "data", "indices", "indptr"}
    {"$obj": i, "$id": n, "state": tree}    an object of class types[i]; {"$ref": n} is the same object again

Objects are written as pickle would write them (``__getstate__``) and rebuilt as pickle would
(``cls.__new__(cls)``, then ``__setstate__(state)`` or the instance dict updated), but only for the classes
the reader names (``types``): a class name in a file is looked up in that list, never imported.
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np

from .. import __version__
from .errors import InputError
from .io import atomic_path

FORMAT = "mesofoam-checkpoint"
VERSION = 2
HEADER, STATE = "header.json", "state.json"
_SCALAR_KINDS = "biufc"
_SPARSE = ("csc_matrix", "csr_matrix", "csc_array", "csr_array")
_STAMP = (1980, 1, 1, 0, 0, 0)


class Refused(InputError):
    """A checkpoint that is not read (one line: what it is and what to do)."""


def class_name(cls) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


# ---------------------------------------------------------------------------------------- writing
def write(path, header: dict, state, types=()) -> None:
    """Write the checkpoint of ``state`` to ``path`` atomically (``core.io.atomic_path``); ``header``:
    kind, fingerprint, count; ``types``: the classes whose objects ``state`` may hold."""
    enc = _Encoder(types)
    tree = enc(state)
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED) as zf:
        _members(zf, header, enc, tree)


def dumps(header: dict, state, types=()) -> bytes:
    """The bytes :func:`write` would write (the same archive, in memory)."""
    enc = _Encoder(types)
    tree = enc(state)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as zf:
        _members(zf, header, enc, tree)
    return out.getvalue()


def _members(zf: zipfile.ZipFile, header: dict, enc, tree) -> None:
    sums = {}
    for n, a in enumerate(enc.arrays):
        name = f"arrays/{n}.npy"
        with zf.open(zipfile.ZipInfo(name, _STAMP), "w", force_zip64=a.nbytes > 2 ** 30) as fh:
            out = _Hashed(fh)
            np.lib.format.write_array(out, a, allow_pickle=False)
        sums[name] = out.sha.hexdigest()
    doc = json.dumps({"types": enc.types, "tree": tree}, allow_nan=False, separators=(",", ":")).encode()
    zf.writestr(zipfile.ZipInfo(STATE, _STAMP), doc)
    sums[STATE] = hashlib.sha256(doc).hexdigest()
    head = {"format": FORMAT, "version": VERSION, **header, "mesofoam_version": __version__, "sha256": sums}
    zf.writestr(zipfile.ZipInfo(HEADER, _STAMP), json.dumps(head, allow_nan=False, indent=1).encode())


class _Hashed:
    """A file's ``write`` that hashes what goes through it."""

    def __init__(self, fh):
        self.fh, self.sha = fh, hashlib.sha256()

    def write(self, data) -> int:
        self.sha.update(data)
        return self.fh.write(data)


class _Encoder:
    def __init__(self, types):
        self.allowed = {cls: class_name(cls) for cls in types}
        self.types, self._type_index = [], {}
        self.arrays, self._array_index = [], {}
        self._objects, self._keep = {}, []  # id -> n; the objects kept alive while ids are in use

    def __call__(self, x):
        t = type(x)
        if x is None or t is bool or t is str:
            return x
        if t is int:
            return x
        if t is float:
            return x if math.isfinite(x) else {"$float": repr(x)}
        if isinstance(x, np.ndarray) and t is np.ndarray:
            return {"$array": self._array(x)}
        if isinstance(x, np.generic):
            if x.dtype.kind not in _SCALAR_KINDS:
                raise TypeError(f"a checkpoint cannot hold a numpy {x.dtype} scalar")
            return {"$scalar": x.dtype.str, "hex": x.tobytes().hex()}
        if t is list:
            return [self(v) for v in x]
        if t is tuple:
            return {"$tuple": [self(v) for v in x]}
        if t is set or t is frozenset:
            return {f"${t.__name__}": [self(v) for v in x]}
        if t is dict:
            if all(type(k) is str and not k.startswith("$") for k in x):
                return {k: self(v) for k, v in x.items()}
            return {"$dict": [[self(k), self(v)] for k, v in x.items()]}
        if t is bytes:
            return {"$bytes": x.hex()}
        if t.__name__ in _SPARSE and t.__module__.startswith("scipy.sparse"):
            return {"$sparse": t.__name__, "shape": list(map(int, x.shape)), "data": self(x.data),
                    "indices": self(x.indices), "indptr": self(x.indptr)}
        if t not in self.allowed:
            raise TypeError(f"a checkpoint of this run may not hold a {class_name(t)} (not in its types)")
        if id(x) in self._objects:
            return {"$ref": self._objects[id(x)]}
        n = self._objects[id(x)] = len(self._objects)
        self._keep.append(x)
        if t not in self._type_index:
            self._type_index[t] = len(self.types)
            self.types.append(self.allowed[t])
        return {"$obj": self._type_index[t], "$id": n, "state": self(x.__getstate__())}

    def _array(self, a: np.ndarray) -> int:
        if a.dtype.hasobject:
            raise TypeError("a checkpoint cannot hold an object array")
        if id(a) not in self._array_index:
            self._array_index[id(a)] = len(self.arrays)
            self.arrays.append(a)
            self._keep.append(a)
        return self._array_index[id(a)]


# ---------------------------------------------------------------------------------------- reading
def read(path, types=(), check=None):
    """(header, state) of the checkpoint at ``path``; ``check(header)`` may refuse it (kind, run)
    before its payload is read. Anything else than a sound checkpoint of this format: :class:`Refused`."""
    path = Path(path)
    what = f"cannot read checkpoint {path}"
    try:
        with open(path, "rb") as fh:
            start = fh.read(256)
        size = os.path.getsize(path)
    except OSError as exc:
        raise Refused(f"{what}: {exc.strerror or type(exc).__name__}") from None
    if not start.startswith(b"PK\x03\x04"):
        raise Refused(f"{what}: {_not_ours(start)}")
    try:
        zf = zipfile.ZipFile(path)
    except Exception as exc:
        raise Refused(f"{what}: damaged or truncated ({_why(exc)}); delete it to start the run afresh") from None
    with zf:
        header = _header(zf, size, what)
        if check is not None:
            check(header)
        data = {}
        for name, digest in header["sha256"].items():
            try:
                data[name] = zf.read(name)
            except Exception as exc:
                raise Refused(f"{what}: damaged ({_why(exc)}); delete it to start the run afresh") from None
            if hashlib.sha256(data[name]).hexdigest() != digest:
                raise Refused(f"{what}: damaged ({name} does not match its SHA-256 checksum); delete it to "
                              "start the run afresh")
    try:
        doc = json.loads(data[STATE], parse_constant=_no_constant)
        state = _Decoder(doc["types"], types, data)(doc["tree"])
    except _NotAllowed as exc:
        raise Refused(f"{what}: {exc}") from None
    except Exception as exc:
        raise Refused(f"{what}: inconsistent content ({_why(exc)}); delete it to start the run afresh") from None
    return header, state


def _not_ours(start: bytes) -> str:
    if start[:1] == b"\x80" and b"mesofoam-checkpoint" in start:
        return ("it is in the old pickle format (version 1), which is never loaded because a pickle can run "
                "code; delete it and start the run afresh")
    if start[:1] == b"\x80":
        return ("it is a pickle, which is never loaded because a pickle can run code; delete it or choose "
                "another --checkpoint file")
    return ("not a mesofoam checkpoint (not a zip archive of format 2); delete it or choose another "
            "--checkpoint file")


def _why(exc: Exception) -> str:
    return " ".join(str(exc).split())[:120] or type(exc).__name__


def _no_constant(name):
    raise ValueError(f"JSON constant {name} is not allowed")


def _header(zf: zipfile.ZipFile, size: int, what: str) -> dict:
    infos = zf.infolist()
    if any(i.compress_type != zipfile.ZIP_STORED or i.file_size != i.compress_size for i in infos) \
            or sum(i.file_size for i in infos) > size:
        raise Refused(f"{what}: not a mesofoam checkpoint (compressed or oversized members); delete it or "
                      "choose another --checkpoint file")
    names = [i.filename for i in infos]
    if HEADER not in names:
        raise Refused(f"{what}: not a mesofoam checkpoint (no {HEADER}); delete it or choose another "
                      "--checkpoint file")
    try:
        h = json.loads(zf.read(HEADER), parse_constant=_no_constant)
    except Exception as exc:
        raise Refused(f"{what}: damaged ({_why(exc)}); delete it to start the run afresh") from None
    if not (isinstance(h, dict) and h.get("format") == FORMAT):
        raise Refused(f"{what}: not a mesofoam checkpoint (its header names no format {FORMAT!r}); delete "
                      "it or choose another --checkpoint file")
    if h.get("version") != VERSION:
        by = h.get("mesofoam_version")
        raise Refused(f"{what}: it is of checkpoint format version {h.get('version')!r} (mesofoam {by}); this "
                      f"mesofoam reads version {VERSION}: resume with mesofoam {by}, or delete it to start the "
                      "run afresh")
    sums = h.get("sha256")
    ok = (isinstance(h.get("kind"), str) and isinstance(h.get("fingerprint"), str)
          and type(h.get("count")) is int and h["count"] >= 0 and isinstance(sums, dict) and STATE in sums
          and all(isinstance(v, str) for v in sums.values()) and sorted(names) == sorted([HEADER, *sums]))
    if not ok:
        raise Refused(f"{what}: damaged (its header does not describe its members); delete it to start the "
                      "run afresh")
    return h


class _NotAllowed(Exception):
    pass


class _Decoder:
    def __init__(self, names, types, data: dict):
        allowed = {class_name(cls): cls for cls in types}
        if not isinstance(names, list):
            raise ValueError("no list of types")
        self.classes = []
        for name in names:
            if not isinstance(name, str) or name not in allowed:
                raise _NotAllowed(f"it holds an object of class {str(name)[:80]!r}, which a checkpoint of this "
                              "run may not hold; delete it or choose another --checkpoint file")
            self.classes.append(allowed[name])
        self.data, self.arrays, self.objects = data, {}, {}

    def __call__(self, x):
        t = type(x)
        if x is None or t in (bool, int, float, str):
            return x
        if t is list:
            return [self(v) for v in x]
        if t is not dict:
            raise ValueError(f"unexpected JSON {t.__name__}")
        if not any(k.startswith("$") for k in x):
            return {k: self(v) for k, v in x.items()}
        keys = frozenset(x)
        if keys == {"$tuple"}:
            return tuple(self(v) for v in _list(x["$tuple"]))
        if keys == {"$set"}:
            return set(self(v) for v in _list(x["$set"]))
        if keys == {"$frozenset"}:
            return frozenset(self(v) for v in _list(x["$frozenset"]))
        if keys == {"$dict"}:
            out = {}
            for pair in _list(x["$dict"]):
                k, v = _list(pair, 2)
                out[self(k)] = self(v)
            return out
        if keys == {"$float"} and x["$float"] in ("nan", "inf", "-inf"):
            return float(x["$float"])
        if keys == {"$scalar", "hex"}:
            dt = np.dtype(str(x["$scalar"]))
            raw = bytes.fromhex(x["hex"])
            if dt.kind not in _SCALAR_KINDS or len(raw) != dt.itemsize:
                raise ValueError(f"bad numpy scalar {dt}")
            return np.frombuffer(raw, dt)[0]
        if keys == {"$bytes"}:
            return bytes.fromhex(x["$bytes"])
        if keys == {"$array"}:
            return self._array(x["$array"])
        if keys == {"$sparse", "shape", "data", "indices", "indptr"} and x["$sparse"] in _SPARSE:
            import scipy.sparse as sp

            parts = [self(x[k]) for k in ("data", "indices", "indptr")]
            if not all(type(p) is np.ndarray for p in parts):
                raise ValueError("a sparse matrix of other than arrays")
            return getattr(sp, x["$sparse"])(tuple(parts), shape=tuple(int(n) for n in _list(x["shape"], 2)))
        if keys == {"$obj", "$id", "state"}:
            cls = self.classes[_index(x["$obj"], len(self.classes))]
            n = x["$id"]
            if type(n) is not int or n in self.objects:
                raise ValueError("bad object id")
            obj = self.objects[n] = cls.__new__(cls)
            state = self(x["state"])
            if hasattr(cls, "__setstate__"):
                obj.__setstate__(state)
            elif state is not None:
                if type(state) is not dict:
                    raise ValueError(f"the state of a {cls.__name__} is not a dict")
                obj.__dict__.update(state)
            return obj
        if keys == {"$ref"} and x["$ref"] in self.objects:
            return self.objects[x["$ref"]]
        raise ValueError(f"unknown tag {sorted(keys)[0][:40]!r}")

    def _array(self, n) -> np.ndarray:
        if n not in self.arrays:
            name = f"arrays/{_index(n, len(self.data))}.npy"
            a = np.load(io.BytesIO(self.data[name]), allow_pickle=False)
            if type(a) is not np.ndarray:
                raise ValueError(f"{name} is not one array")
            self.arrays[n] = a
        return self.arrays[n]


def _list(x, n=None) -> list:
    if type(x) is not list or (n is not None and len(x) != n):
        raise ValueError("malformed list")
    return x


def _index(i, n: int) -> int:
    if type(i) is not int or not 0 <= i < n:
        raise ValueError("index out of range")
    return i
