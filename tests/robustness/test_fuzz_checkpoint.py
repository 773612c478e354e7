"""Predictor checkpoints: `load_checkpoint` on truncated, bit-flipped, spliced and oversized
`.pt` files, lying `.json` configurations and pickles that would run code."""

from __future__ import annotations

import functools
import io
import json
import pickle
import pickletools
import struct
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import torch
from hypothesis import event, given, settings
from hypothesis import strategies as st

from sffaudit.predictor.checkpoint import load_checkpoint, save_checkpoint
from sffaudit.predictor.model import ClaimPredictor, ModelConfig
from sffaudit.predictor.raster import RasterConfig

from ._support import FUZZ, MAX_PEAK_MB, child_peak_rss_mb, clean_outcome, damaged

SMALL = ModelConfig(raster_px=16, conv_width=2, hidden=8, horizon=3, n_modes=2)


@functools.cache
def checkpoint_files() -> tuple[bytes, bytes]:
    """(predictor.pt bytes, predictor.json bytes) of a tiny valid checkpoint."""
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as tmp:
        pt = save_checkpoint(
            ClaimPredictor(SMALL), RasterConfig(size_px=16, origin_col_px=4), Path(tmp) / "p.pt"
        )
        return pt.read_bytes(), pt.with_suffix(".json").read_bytes()


PT, CFG = checkpoint_files()


def _load(path: Path) -> Any:
    model, raster, _ = load_checkpoint(path)
    assert model.config.raster_px == raster.size_px
    return model


def _outcome(pt: bytes, cfg: bytes = CFG) -> str:
    return clean_outcome(_load, pt, "p.pt", files={"p.json": cfg})


# ------------------------------------------------------------------ crafted hostile files
def rewrite_numel(pt: bytes, numel: int) -> bytes:
    """The checkpoint with every storage's declared element count in data.pkl set to `numel`."""
    zin = zipfile.ZipFile(io.BytesIO(pt))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename.endswith("data.pkl"):
                ops = list(pickletools.genops(data))
                new, last = bytearray(), 0
                for k, (op, _, _) in enumerate(ops):
                    if op.name != "BINPERSID":
                        continue
                    j = k - 1
                    while ops[j][0].name != "TUPLE":
                        j -= 1
                    new += data[last : ops[j - 1][2]] + b"\x8a\x08" + struct.pack("<q", numel)
                    last = ops[j][2]
                data = bytes(new + data[last:])
            zout.writestr(info, data)
    return out.getvalue()


def lie_zip_size(pt: bytes, suffix: str, size: int) -> bytes:
    """The checkpoint with the zip headers of entry `*suffix` declaring `size` bytes."""
    zin = zipfile.ZipFile(io.BytesIO(pt))
    data = bytearray(pt)
    for info in zin.infolist():
        if not info.filename.endswith(suffix):
            continue
        struct.pack_into("<II", data, info.header_offset + 18, size, size)
        pos = data.find(b"PK\x01\x02")
        while pos >= 0:
            nlen = struct.unpack_from("<H", data, pos + 28)[0]
            if bytes(data[pos + 46 : pos + 46 + nlen]) == info.filename.encode():
                struct.pack_into("<II", data, pos + 20, size, size)
            pos = data.find(b"PK\x01\x02", pos + 4)
    return bytes(data)


def lying_config(**model: Any) -> bytes:
    doc = json.loads(CFG)
    doc["model"].update(model)
    if "raster_px" in model:
        doc["raster"]["size_px"] = model["raster_px"]
    return json.dumps(doc).encode()


class _Touch:
    """A pickle that would create `marker` when unpickled."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (Path.touch, (self.marker,))


# ------------------------------------------------------------------ tests
def test_valid_checkpoint_loads() -> None:
    assert _outcome(PT) == "ok"


@settings(FUZZ, max_examples=150)
@given(damaged(PT))
def test_damaged_weights(pt: bytes) -> None:
    event(_outcome(pt))


@settings(FUZZ, max_examples=150)
@given(damaged(CFG))
def test_damaged_configuration(cfg: bytes) -> None:
    event(_outcome(PT, cfg))


SIZES = ("in_channels", "raster_px", "n_features", "horizon", "n_modes", "conv_width", "hidden")


@settings(FUZZ, max_examples=150)
@given(
    st.dictionaries(
        st.sampled_from([*SIZES, "label_dt_s"]),
        st.one_of(
            st.integers(-2, 10**14),
            st.integers(2**63, 2**80),
            st.floats(allow_nan=True),
            st.text(max_size=3),
            st.none(),
            st.lists(st.integers(), max_size=2),
        ),
        min_size=1,
        max_size=3,
    )
)
def test_configuration_that_lies_about_shapes(model: dict[str, Any]) -> None:
    """Sizes up to 10^14 must be refused by shape, not by allocating the model they describe."""
    event(_outcome(PT, lying_config(**model)))


def test_huge_declared_tensor_and_zip_entry() -> None:
    for pt in (
        rewrite_numel(PT, 10**12),
        rewrite_numel(PT, -5),
        lie_zip_size(PT, "data/0", 2**32 - 1),
        lie_zip_size(rewrite_numel(PT, 10**9), "data/0", 4 * 10**9),
        lie_zip_size(PT, "data.pkl", 2**31),
    ):
        assert _outcome(pt) == "CheckpointError"


def test_pickle_payloads_never_run(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"w": _Touch(marker)}, buf)
    legacy = pickle.dumps({"w": _Touch(marker)}, protocol=2)
    for pt in (buf.getvalue(), legacy):
        assert _outcome(pt) == "CheckpointError"
    assert not marker.exists()


def test_hostile_checkpoints_stay_in_bounded_memory() -> None:
    """Peak RSS of a child loading every hostile checkpoint grows by less than MAX_PEAK_MB over
    its peak after loading the valid one (torch allocations are invisible to tracemalloc)."""
    with tempfile.TemporaryDirectory() as tmp:
        cases = {
            "lie_conv": (PT, lying_config(conv_width=10_000)),
            "lie_hidden": (PT, lying_config(hidden=100_000)),
            "lie_raster": (PT, lying_config(raster_px=1_000_000)),
            "numel": (rewrite_numel(PT, 10**12), CFG),
            "zip": (lie_zip_size(rewrite_numel(PT, 10**9), "data/0", 4 * 10**9), CFG),
        }
        for name, (pt, cfg) in cases.items():
            (Path(tmp) / f"{name}.pt").write_bytes(pt)
            (Path(tmp) / f"{name}.json").write_bytes(cfg)
        (Path(tmp) / "ok.pt").write_bytes(PT)
        (Path(tmp) / "ok.json").write_bytes(CFG)
        head = (
            "import resource, sys\nfrom sffaudit.errors import CheckpointError\n"
            "from sffaudit.predictor.checkpoint import load_checkpoint\n"
            f"load_checkpoint({tmp!r} + '/ok.pt')\n"
            "print('BASE', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n"
        )
        body = "".join(
            f"try:\n    load_checkpoint({tmp!r} + '/{n}.pt')\n    sys.exit(3)\n"
            "except CheckpointError:\n    pass\n"
            for n in cases
        )
        rc, peak_mb, out = child_peak_rss_mb(head + body)
        assert rc == 0, out
        base_mb = float(out.split("BASE", 1)[1].split()[0])
        assert peak_mb - base_mb < MAX_PEAK_MB, (peak_mb, base_mb)
