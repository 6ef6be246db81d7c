"""Forward time and FLOPs of H4D per 30-frame window (encode + stage-2 decode, clothed and
naked bodies), for the shipped training configs (`paper` = REFERENCE widths, `cpu`), with
the machine's measured matmul rate so the ratio to the compute limit is visible.

    python benchmarks/bench_model_forward.py --points 8192 --repeats 5

The LMM basis here is a random orthonormal one of the reference size (4 + 86
components): the cost of the network does not depend on its values. FLOPs are counted
with torch.utils.flop_counter for dense ops, plus an analytic count of what the counter does not
see: the graph decoder's sparse matmuls (2 * nnz * channels each) and in-place addmm_.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from h4d.body.model import BodyModel  # noqa: E402
from h4d.geometry.graph import ChebConv  # noqa: E402
from h4d.model.config import H4DConfig  # noqa: E402
from h4d.model.h4d import H4D  # noqa: E402
from h4d.model.lmm import PCA, LinearMotionModel  # noqa: E402
from h4d.model.offset_decoder import OffsetDecoder  # noqa: E402


def random_lmm(fingerprint: str, num_rot: int = 4, num_body: int = 86, frames: int = 30) -> LinearMotionModel:
    rng = np.random.default_rng(0)

    def pca(dim: int, k: int) -> PCA:
        q, _ = np.linalg.qr(rng.normal(size=(dim, k)))
        spectrum = np.sort(rng.random(dim))[::-1]
        return PCA(
            mean=np.zeros(dim),
            components=q.T,
            explained_variance=spectrum,
            explained_variance_ratio=spectrum / spectrum.sum(),
        )

    return LinearMotionModel(
        pca(3 * (frames - 1), num_rot), pca(69 * (frames - 1), num_body), frames, 30.0, fingerprint, 0.9, 0.9, 0
    )


def uncounted_flops(decoder: OffsetDecoder, batch: int) -> int:
    """FLOPs of the decoder for `batch` frames that FlopCounterMode does not see: the sparse
    matmuls (2 * nnz * columns) and the in-place addmm_ of Chebyshev terms k >= 1."""
    nnz = lambda m: int(m._nnz())  # noqa: E731
    total, level = 0, decoder.config.num_levels - 1
    channels = decoder.config.coarse_channels
    widths = (decoder.config.coarse_channels,) + tuple(decoder.config.block_widths)

    def cheb(conv: ChebConv, level: int) -> int:
        vertices = decoder.level_sizes[level]
        sparse = 2 * nnz(decoder.laplacian(level)) * batch * conv.in_channels * (conv.order - 1)
        dense = 2 * vertices * batch * conv.in_channels * conv.out_channels * (conv.order - 1)
        return sparse + dense

    for b, (block, block_level) in enumerate(zip(decoder.blocks, decoder.levels)):
        for step in range(level - 1, block_level - 1, -1):
            total += 2 * nnz(getattr(decoder, f"upsample_{step}")) * batch * channels
        level = block_level
        for conv in list(block.convs) + ([block.shortcut] if block.shortcut is not None else []):
            total += cheb(conv, level)
        channels = widths[b + 1]
    return total + cheb(decoder.out_conv, 0)


def matmul_gflops(size: int = 2048, repeats: int = 5) -> float:
    a, b = torch.randn(size, size), torch.randn(size, size)
    a @ b
    start = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * size**3 * repeats / (time.perf_counter() - start) / 1e9


def train_step_seconds(model: H4D, cloud: torch.Tensor, repeats: int) -> float:
    """Median seconds of one stage-2 forward + backward of the reference loss (zero targets)."""
    from h4d.model.losses import Targets, h4d_loss

    v = model.body.num_vertices
    frames = cloud.shape[1]
    targets = Targets(
        betas=torch.zeros(cloud.shape[0], 10),
        vertices=torch.zeros(cloud.shape[0], frames, v, 3),
        offsets=torch.zeros(cloud.shape[0], frames, v, 3),
    )
    times = []
    for _ in range(repeats + 1):
        model.zero_grad(set_to_none=True)
        start = time.perf_counter()
        codes = model.encode(cloud)
        out = model.decode(codes, stage=2, with_clothed=False)
        h4d_loss(codes, out, targets, model.config.stage2_loss)["total"].backward()
        times.append(time.perf_counter() - start)
    return statistics.median(times[1:])  # the first is a warm-up


def bench(
    name: str, config: H4DConfig, body: BodyModel, points: int, repeats: int, cache: Path, backward: bool
) -> dict:
    torch.manual_seed(0)
    model = H4D(config, body, random_lmm(body.fingerprint), hierarchy_cache=cache).eval()
    cloud = torch.randn(1, config.num_frames, points, 3) * 0.3
    params = {
        part: sum(p.numel() for p in getattr(model, part).parameters())
        for part in ("encoder", "motion_comp", "shape_comp")
    }
    with torch.no_grad():
        model(cloud, stage=2)  # warm-up
        times, encode_times = [], []
        for _ in range(repeats):
            start = time.perf_counter()
            codes = model.encode(cloud)
            mid = time.perf_counter()
            model.decode(codes, stage=2)
            end = time.perf_counter()
            times.append(end - start)
            encode_times.append(mid - start)
        counter = FlopCounterMode(display=False)
        with counter:
            codes = model.encode(cloud)
        encode_flops = counter.get_total_flops()
        counter = FlopCounterMode(display=False)
        with counter:
            model.decode(codes, stage=2)
        decode_flops = counter.get_total_flops() + uncounted_flops(model.shape_comp.decoder, config.num_frames)
    result = {
        "config": name,
        "points_per_frame": points,
        "frames": config.num_frames,
        "vertices": body.num_vertices,
        "mesh_levels": model.shape_comp.decoder.level_sizes,
        "parameters": params,
        "forward_s_median": statistics.median(times),
        "encode_s_median": statistics.median(encode_times),
        "decode_s_median": statistics.median(times) - statistics.median(encode_times),
        "encode_gflop": encode_flops / 1e9,
        "decode_gflop": decode_flops / 1e9,
    }
    if backward:
        result["train_step_s_median"] = train_step_seconds(model.train(), cloud, repeats)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--body", default="open-smpl")
    parser.add_argument("--points", type=int, default=8192)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument(
        "--configs", nargs="+", default=["paper", "cpu"], help="shipped configs (paper, cpu, tiny) or YAML paths"
    )
    parser.add_argument("--backward", action="store_true", help="also time a stage-2 forward+backward (batch 1)")
    parser.add_argument("--cache", type=Path, default=Path.home() / ".cache" / "h4d" / "mesh_hierarchy")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    body = BodyModel.load(args.body)
    machine = {"device": "cpu", "threads": torch.get_num_threads(), "matmul_gflops": round(matmul_gflops(), 1)}
    print(json.dumps(machine))
    from h4d.train.config import load_run_config

    for name in args.configs:
        config = load_run_config(name).model
        result = bench(name, config, body, args.points, args.repeats, args.cache, args.backward)
        # time the FLOPs would take at the measured matmul rate, over the measured time
        limit_s = (result["encode_gflop"] + result["decode_gflop"]) / machine["matmul_gflops"]
        result["compute_limit_s"] = limit_s
        result["ratio_to_limit"] = result["forward_s_median"] / limit_s
        print(json.dumps(result))


if __name__ == "__main__":
    main()
