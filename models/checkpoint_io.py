"""Checkpoints a team can share: loading one never unpickles an arbitrary object.

Three safe formats, one per kind of model:

- numpy estimators: one ``.npz`` (``np.savez``) holding the arrays and a JSON document (stored as a
  uint8 array ``__json__``); read with ``np.load(allow_pickle=False)``, so a file of pickled data, or
  an object array inside the archive, is refused before anything is executed.
- scikit-learn estimators: ``skops.io`` files loaded with skops' default trusted types only (numpy
  and scikit-learn), never a type the file names beyond those (the SVM estimator of a family uses it).
- torch / Lightning files: ``weights_only=True`` (tensors, containers and primitive types; an
  arbitrary global in the pickle stream is refused by torch's restricted unpickler).

Each refusal is a ``CheckpointRefusedError`` (a ``ValueError``) naming the file.

Every archive is byte-stable: the same model gives the same bytes on every run and machine (no write
times, no memory addresses; skops files through ``canonical_skops``), so a rerun of a DVC stage leaves
its output hashes, and ``dvc.lock``, unchanged.
"""

from __future__ import annotations

import json
import os
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import ConfigError, MissingFileError

JSON_KEY = "__json__"
ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)   # the entries' time in a byte-stable archive (zip's earliest)
_ARRAY, _ITEMS = "__array__", "__items__"


class CheckpointRefusedError(ConfigError):
    """A checkpoint that is not in a safe format (e.g. a pickle), or is damaged; the message names the file."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        super().__init__(f"checkpoint '{self.path}': {reason}")


def pack(obj: Any, arrays: dict[str, np.ndarray], prefix: str = "a") -> Any:
    """``obj`` (nested dicts / lists / tuples / numbers / strings / None / numpy arrays and scalars)
    as a JSON-able tree; each array becomes ``{"__array__": key}`` with the array put in ``arrays``.
    A dict whose keys are not all strings is kept as ``{"__items__": [[key, value], ...]}`` (float
    keys such as ridge penalties come back as floats); tuples come back as lists."""
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            raise TypeError(f"an object array cannot be saved safely (at {prefix})")
        key = f"{prefix}{len(arrays)}"
        arrays[key] = obj
        return {_ARRAY: key}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        if all(isinstance(k, str) for k in obj) and not ({_ARRAY, _ITEMS} & set(obj)):
            return {k: pack(v, arrays, prefix) for k, v in obj.items()}
        return {_ITEMS: [[pack(k, arrays, prefix), pack(v, arrays, prefix)] for k, v in obj.items()]}
    if isinstance(obj, (list, tuple)):
        return [pack(v, arrays, prefix) for v in obj]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cannot save a {type(obj).__name__} safely (at {prefix}); use arrays, numbers, strings, lists and dicts")


def unpack(tree: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The inverse of ``pack``."""
    if isinstance(tree, dict):
        if set(tree) == {_ARRAY}:
            return arrays[tree[_ARRAY]]
        if set(tree) == {_ITEMS}:
            return {_hashable(unpack(k, arrays)): unpack(v, arrays) for k, v in tree[_ITEMS]}
        return {k: unpack(v, arrays) for k, v in tree.items()}
    if isinstance(tree, list):
        return [unpack(v, arrays) for v in tree]
    return tree


def _hashable(key: Any) -> Any:
    return tuple(key) if isinstance(key, list) else key


def restamp_zip(path: str | Path, rename: dict[str, str] | None = None, replace: dict[str, bytes] | None = None) -> Path:
    """Rewrite the zip archive ``path`` in place (a temporary file, then a rename) with every entry's
    time set to ``ZIP_EPOCH`` and fixed permissions, its order and compression kept (``ZipFile.writestr``
    of a name, as skops uses it, stamps the time of writing). ``rename``: old -> new entry names; ``replace``: an entry's
    new content (by its new name)."""
    path = Path(path)
    rename, replace = rename or {}, replace or {}
    with zipfile.ZipFile(path) as src:
        entries = [(info, src.read(info.filename)) for info in src.infolist()]
    tmp = path.with_name(f".{path.name}.restamp-{os.getpid()}")
    with zipfile.ZipFile(tmp, "w") as dst:
        for info, data in entries:
            name = rename.get(info.filename, info.filename)
            stable = zipfile.ZipInfo(name, date_time=ZIP_EPOCH)
            stable.compress_type, stable.external_attr = info.compress_type, 0o644 << 16
            dst.writestr(stable, replace.get(name, data))
    os.replace(tmp, path)
    return path


def canonical_skops(path: str | Path) -> Path:
    """Make a ``skops.io`` file byte-stable in place: skops names its array entries and ``__id__``
    fields by the objects' memory addresses (``id(obj)``) or a random uuid; they are renumbered in
    order of appearance (the same objects share a number, as they shared an address), the entries
    renamed, and the archive restamped (``restamp_zip``). It loads exactly as before."""
    path = Path(path)
    with zipfile.ZipFile(path) as z:
        schema, names = json.loads(z.read("schema.json")), set(z.namelist())
    ids: dict[int, int] = {}
    files: dict[str, str] = {}

    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            out = {}
            for key, value in node.items():
                if key == "__id__" and isinstance(value, int):
                    out[key] = ids.setdefault(value, len(ids) + 1)
                elif key == "file" and isinstance(value, str) and value in names:
                    out[key] = files.setdefault(value, f"{len(files) + 1}{Path(value).suffix}")
                else:
                    out[key] = walk(value)
            return out
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    stable = walk(schema)
    return restamp_zip(path, rename=files, replace={"schema.json": json.dumps(stable, indent=2).encode()})


def save_npz_json(path: str | Path, document: dict[str, Any]) -> Path:
    """Write ``document`` (see ``pack``) to ``path`` (an ``.npz``) atomically (a temporary file in the
    same folder, then a rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    tree = pack(document, arrays)
    arrays[JSON_KEY] = np.frombuffer(json.dumps(tree).encode(), dtype=np.uint8)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:    # a file object: np.savez would append ".npz" to a name
        np.savez(f, **arrays)   # zipfile.open stamps 1980-01-01: the same arrays, the same bytes
    os.replace(tmp, path)
    return path


def load_npz_json(path: str | Path) -> dict[str, Any]:
    """The document ``save_npz_json`` wrote; a pickle, an object array or a damaged file is refused
    (``CheckpointRefusedError``) without executing anything."""
    path = Path(path)
    if not path.exists():
        raise MissingFileError(f"checkpoint '{path}' does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            if not isinstance(z, np.lib.npyio.NpzFile):
                raise CheckpointRefusedError(path, "not an .npz archive of arrays + JSON (a bare array)")
            if JSON_KEY not in z.files:
                raise CheckpointRefusedError(path, f"no '{JSON_KEY}' entry: not written by models.checkpoint_io")
            arrays = {k: z[k] for k in z.files}
    except CheckpointRefusedError:
        raise
    except ValueError as exc:  # numpy: "Cannot load file containing pickled data when allow_pickle=False", object arrays
        raise CheckpointRefusedError(path, f"refused: {exc} (pickles are never loaded; re-save with the current code)") from None
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise CheckpointRefusedError(path, f"not a readable .npz archive: {exc}") from None
    try:
        tree = json.loads(arrays.pop(JSON_KEY).tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointRefusedError(path, f"damaged JSON document: {exc}") from None
    return unpack(tree, arrays)


def load_lightning(cls: type, path: str | Path, **kwargs: Any) -> Any:
    """``cls.load_from_checkpoint(path, map_location="cpu", weights_only=True)``: torch's restricted
    unpickler (explicit, so an environment's ``TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD`` cannot turn it off);
    a file with arbitrary globals is refused (``CheckpointRefusedError`` naming the file)."""
    path = Path(path)
    if not path.exists():
        raise MissingFileError(f"checkpoint '{path}' does not exist")
    try:
        return cls.load_from_checkpoint(str(path), map_location="cpu", weights_only=True, **kwargs)
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointRefusedError(path, f"refused by torch's weights-only loader: {first}") from None


def load_torch(path: str | Path) -> Any:
    """``torch.load(path, map_location="cpu", weights_only=True)`` with the refusal naming the file."""
    import torch

    path = Path(path)
    if not path.exists():
        raise MissingFileError(f"checkpoint '{path}' does not exist")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointRefusedError(path, f"refused by torch's weights-only loader: {first}") from None
