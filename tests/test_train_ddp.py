"""Two CPU processes (gloo, the torchrun environment) train the tiny config on the toy
dataset: their replicas must stay identical, and their batch shards must differ."""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path

import torch
import torch.multiprocessing as mp

from h4d.train.batches import BatchPlan


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _worker(
    rank: int, world: int, port: int, root: str, out: str, src: str, stage: int = 1, overrides: tuple[str, ...] = ()
) -> None:
    # the environment torchrun gives each process
    os.environ.update(
        {
            "MASTER_ADDR": "127.0.0.1",
            "MASTER_PORT": str(port),
            "RANK": str(rank),
            "WORLD_SIZE": str(world),
            "LOCAL_RANK": str(rank),
        }
    )
    sys.path[:0] = [src, str(Path(__file__).parent)]
    from conftest import make_toy_body_arrays, toy_pose_offsets
    from h4d.body.model import BodyModel
    from h4d.model.checkpoint import model_state
    from h4d.train.config import load_run_config
    from h4d.train.trainer import TrainRequest, train

    body = BodyModel(make_toy_body_arrays(), name="toy")
    config = load_run_config("tiny", ["train.val_every=1000", *overrides])
    result = train(
        TrainRequest(
            config,
            stage,
            Path(root),
            Path(out),
            max_steps=6,
            body=body,
            pose_offsets_fn=toy_pose_offsets,
            progress=False,
        )
    )
    torch.save(model_state(result.model), Path(out) / f"rank{rank}.pt")


def test_two_process_ddp_keeps_replicas_identical(toy_dataset, tmp_path):
    root = toy_dataset[0]
    out = tmp_path / "ddp"
    out.mkdir()
    src = str(Path(__file__).resolve().parents[1] / "src")
    mp.spawn(_worker, args=(2, _free_port(), str(root), str(out), src), nprocs=2, join=True)
    a, b = torch.load(out / "rank0.pt"), torch.load(out / "rank1.pt")
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    # rank 0 wrote the checkpoint at the final step, and training moved the weights
    from conftest import make_toy_body_arrays, toy_pose_offsets
    from h4d.body.model import BodyModel
    from h4d.model.checkpoint import load_checkpoint, model_state
    from h4d.train.config import load_run_config
    from h4d.train.trainer import TrainRequest, train

    payload = load_checkpoint(out / "last.pt")
    assert payload["step"] == 6 and payload["extra"]["world_size"] == 2
    assert all(torch.equal(payload["model"][k], a[k]) for k in a)
    body = BodyModel(make_toy_body_arrays(), name="toy")
    initial = train(
        TrainRequest(
            load_run_config("tiny"),
            1,
            root,
            tmp_path / "init",
            max_steps=0,
            body=body,
            pose_offsets_fn=toy_pose_offsets,
            progress=False,
        )
    )
    init = model_state(initial.model)
    trained = [k for k in a if k.startswith("encoder.shape_encoder")]
    assert trained and all(not torch.equal(init[k], a[k]) for k in trained if k.endswith("weight"))


def test_two_process_ddp_stage0(toy_dataset, tmp_path):
    """Stage 0 under DDP: every parameter it trains gets a gradient (DDP refuses otherwise)."""
    from test_train_loop import PART_HEAD

    out = tmp_path / "ddp0"
    out.mkdir()
    src = str(Path(__file__).resolve().parents[1] / "src")
    overrides = (*PART_HEAD, "data.n_points=256", "train.stage0.batch_size=2", "train.stage0.frames_per_window=2")
    mp.spawn(_worker, args=(2, _free_port(), str(toy_dataset[0]), str(out), src, 0, overrides), nprocs=2, join=True)
    a, b = torch.load(out / "rank0.pt"), torch.load(out / "rank1.pt")
    assert all(torch.equal(a[k], b[k]) for k in a)
    from h4d.model.checkpoint import load_checkpoint

    payload = load_checkpoint(out / "last.pt")
    assert payload["step"] == 6 and payload["stage"] == 0 and payload["extra"]["world_size"] == 2


def test_shards_are_disjoint_and_cover_the_epoch():
    plans = [BatchPlan(dataset_size=50, batch_size=4, world_size=2, rank=r, seed=3) for r in range(2)]
    assert plans[0].batches_per_epoch == 6  # floor(50 / 2) = 25 windows per rank -> 6 batches
    shards = [sum(p.batches(0), []) for p in plans]
    assert not set(shards[0]) & set(shards[1])
    assert len(set(shards[0]) | set(shards[1])) == 48
    assert sum(plans[0].batches(1), []) != shards[0]  # a new order every epoch
    assert plans[0].batches(0, start=2) == plans[0].batches(0)[2:]
    assert plans[0].position(13) == (2, 1)
