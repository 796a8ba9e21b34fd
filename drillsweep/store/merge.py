"""Merging the shard files of one sweep or grid into the file an unsharded run writes."""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from ..errors import InputError
from .atlas import ATLAS, same_atlas
from .variables import variables_of
from .write import _open_for_writing, check_writable, refuse_existing


def merge_shards(paths: list[str], out: str, overwrite: bool = False, finish=None
                 ) -> dict[str, int]:
    """Combine the shard files of one sweep into ``out``, whose data equal an unsharded run's;
    ``finish(f)`` completes the merged file before it is renamed into place (a catalogue).

    Refuses shards of different specs, a missing, repeated or extra shard index, a point done in
    two shards, and a point done in none (an unfinished shard: resume it first).
    """
    import shutil

    if not paths:
        raise InputError("merge needs shard files")
    refuse_existing(out, overwrite)
    check_writable(out)
    shards: dict[int, str] = {}
    ref_hash = None
    count = None
    for p in paths:
        if not Path(p).exists():
            raise InputError(f"shard {p} does not exist")
        try:
            with h5py.File(p, "r") as f:
                if f.attrs.get("kind") != "sweep" or "shard_index" not in f.attrs:
                    raise InputError(f"{p} is not a drillsweep shard file (no shard_index)")
                from ..provenance import file_spec_hash

                h, i, n = file_spec_hash(str(f.attrs["spec_json"])), int(f.attrs["shard_index"]), int(f.attrs["shard_count"])
        except OSError as exc:
            raise InputError(f"cannot read shard {p}: {exc}") from None
        if ref_hash is None:
            ref_hash, count = h, n
        elif h != ref_hash:
            raise InputError(f"shard {p} comes from a different spec than {paths[0]} "
                             "(spec_sha256 differs)")
        elif n != count:
            raise InputError(f"shard {p} is shard {i}/{n}, but {paths[0]} is one of {count}")
        if i in shards:
            raise InputError(f"shards {shards[i]} and {p} are both shard {i}/{n} (overlapping)")
        shards[i] = p
    missing = sorted(set(range(count)) - set(shards))
    if missing:
        raise InputError(f"missing shard(s) {', '.join(f'{i}/{count}' for i in missing)}")
    ordered = [shards[i] for i in range(count)]
    tmp = Path(f"{out}.tmp")
    try:
        shutil.copyfile(ordered[0], tmp)
        points = 0
        with _open_for_writing(tmp) as dst:
            owner = {name: np.where(dst[name]["done"][()].astype(bool), 0, -1)
                     for name in dst.keys()
                     if isinstance(dst[name], h5py.Group) and "done" in dst[name]}
            for i, p in enumerate(ordered[1:], start=1):
                with h5py.File(p, "r") as src:
                    if ATLAS in dst and not (ATLAS in src and same_atlas(dst, src)):
                        raise InputError(f"shard {p} holds another atlas than {ordered[0]} "
                                         "(mapped with other settings or code)")
                    for name, own in owner.items():
                        done = src[name]["done"][()].astype(bool)
                        clash = np.flatnonzero((done & (own >= 0)).ravel())
                        if clash.size:
                            first = own.ravel()[clash[0]]
                            raise InputError(f"point {clash[0]} of {name} is done in both "
                                             f"{ordered[first]} and {p} (overlapping)")
                        for var, *_ in variables_of(dst[name]):
                            merged = dst[name][var][()]
                            merged[done] = src[name][var][()][done]
                            dst[name][var][...] = merged
                        merged = dst[name]["done"][()]
                        merged[done] = 1
                        dst[name]["done"][...] = merged
                        own[done] = i
            for name, own in owner.items():
                if np.any(own < 0):
                    k = int(np.flatnonzero(own.ravel() < 0)[0])
                    raise InputError(f"{int(np.count_nonzero(own < 0))} point(s) of {name} are done "
                                     f"in no shard (first: index {k}); resume the unfinished shard")
                points += own.size
            for key in ("shard_index", "shard_count", "shard_split"):
                if key in dst.attrs:            # shard_split: since issue 15
                    del dst.attrs[key]
            dst.attrs["merged_from"] = json.dumps([str(Path(p).name) for p in ordered])
            from ..provenance import now_utc

            dst.attrs["history"] = (str(dst.attrs.get("history", "")) + f"\n{now_utc()} merged "
                                    f"{count} shards").strip()
            if finish is not None:
                finish(dst)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return {"shards": count, "points": points}
