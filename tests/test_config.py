"""h4d.config: typed dataclass configs from YAML with dotted overrides."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from h4d.config import (
    apply_overrides,
    diff_configs,
    dump_yaml,
    from_dict,
    load_config,
    parse_override,
    read_yaml,
    to_dict,
)
from h4d.errors import InputError
from h4d.train.config import CONFIG_DIR, RunConfig, StageConfig, load_run_config


@dataclass
class Inner:
    width: int = 4
    rate: float = 0.5
    name: str = "a"
    flag: bool = False
    sizes: tuple[int, ...] = (1, 2)
    pair: tuple[int, int] = (3, 4)
    limit: int | None = None

    def __post_init__(self) -> None:
        if self.width < 1:
            raise InputError(f"width must be >= 1, got {self.width}")


@dataclass
class Outer:
    inner: Inner = field(default_factory=Inner)
    special: Inner = field(default_factory=lambda: Inner(width=9, name="special"))
    top: int = 1


def test_overrides_are_typed():
    cfg = apply_overrides(
        Outer(),
        [
            "inner.width=7",
            "inner.rate=1e-4",
            "inner.flag=true",
            "inner.name=b",
            "inner.sizes=[5, 6, 7]",
            "inner.pair=8,9",
            "inner.limit=12",
            "top=3",
        ],
    )
    assert cfg.inner.width == 7 and isinstance(cfg.inner.width, int)
    assert cfg.inner.rate == pytest.approx(1e-4) and isinstance(cfg.inner.rate, float)
    assert cfg.inner.flag is True and cfg.inner.name == "b"
    assert cfg.inner.sizes == (5, 6, 7) and cfg.inner.pair == (8, 9) and cfg.inner.limit == 12
    assert cfg.top == 3
    assert apply_overrides(cfg, ["inner.limit=none"]).inner.limit is None
    # the original is untouched
    assert Outer().inner.width == 4


@pytest.mark.parametrize(
    "override, message",
    [
        ("inner.widht=3", "unknown config key 'inner.widht'"),
        ("nope.width=3", "unknown config key 'nope'"),
        ("inner.width=2.5", "'inner.width' must be an integer"),
        ("inner.width=abc", "'inner.width' must be an integer"),
        ("inner.rate=fast", "'inner.rate' must be a number"),
        ("inner.flag=maybe", "'inner.flag' must be true or false"),
        ("inner.pair=[1, 2, 3]", "'inner.pair' must have 2 items"),
        ("inner=3", "'inner' is a section"),
        ("top.x=3", "'top' is not a section"),
        ("inner.width", "must look like section.key=value"),
        ("inner.width=0", "width must be >= 1"),  # the dataclass's own check runs
        ("inner.rate=nan", "is NaN"),
    ],
)
def test_bad_overrides_name_the_key(override, message):
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("(", r"\(")):
        apply_overrides(Outer(), [override])


def test_parse_override_splits_on_first_equals():
    assert parse_override("a.b=x=y") == (["a", "b"], "x=y")
    with pytest.raises(InputError, match="empty key"):
        parse_override("a..b=1")


def test_partial_section_keeps_the_parents_default():
    cfg = from_dict(Outer, {"special": {"rate": 2.0}})
    assert cfg.special.width == 9 and cfg.special.name == "special" and cfg.special.rate == 2.0
    assert cfg.inner == Inner()


def test_from_dict_rejects_wrong_types_and_unknown_keys(tmp_path):
    with pytest.raises(InputError, match="'inner.width' must be an integer, got True"):
        from_dict(Outer, {"inner": {"width": True}})
    with pytest.raises(InputError, match="'inner' must be a mapping"):
        from_dict(Outer, {"inner": [1, 2]})
    with pytest.raises(InputError, match="unknown config key 'inner.colour'"):
        from_dict(Outer, {"inner": {"colour": 1}}, source=tmp_path / "x.yaml")


def test_yaml_round_trip_and_file_errors(tmp_path):
    cfg = apply_overrides(Outer(), ["inner.sizes=[3]", "special.limit=5"])
    path = tmp_path / "c.yaml"
    path.write_text(dump_yaml(cfg))
    assert load_config(Outer, path, tmp_path) == cfg
    bad = tmp_path / "bad.yaml"
    bad.write_text("inner:\n  width: 3\n   rate: [\n")
    with pytest.raises(InputError, match="bad.yaml:.*malformed YAML"):
        read_yaml(bad)
    listed = tmp_path / "list.yaml"
    listed.write_text("- 1\n- 2\n")
    with pytest.raises(InputError, match="must hold a mapping"):
        load_config(Outer, listed, tmp_path)
    with pytest.raises(InputError, match="config file not found"):
        load_config(Outer, tmp_path / "missing.yaml", tmp_path)
    with pytest.raises(InputError, match="unknown config 'nosuch'"):
        load_config(Outer, "nosuch", tmp_path)


def test_diff_configs_lists_dotted_keys():
    a, b = to_dict(Outer()), to_dict(apply_overrides(Outer(), ["inner.rate=0.25", "top=2"]))
    assert diff_configs(a, b) == ["inner.rate", "top"]
    assert diff_configs(a, a) == []


def test_shipped_configs_load_and_paper_is_the_reference():
    names = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
    assert {"paper", "cpu", "tiny"} <= set(names)
    paper = load_run_config("paper")
    differing = diff_configs(to_dict(paper), to_dict(RunConfig()))
    assert differing == ["train.num_workers"]  # everything else is REFERENCE.md's default
    assert paper.data.n_points == 8192 and paper.train.stage1.batch_size == 16 and paper.train.stage2.batch_size == 4
    assert paper.train.stage1.lr_at(199_999) == 1e-4 and paper.train.stage1.lr_at(200_000) == 1e-5
    warm = StageConfig(lr=1e-3, lr_decayed=1e-4, lr_decay_step=10, warmup_steps=4)
    assert [warm.lr_at(s) for s in (0, 1, 3, 9, 10)] == pytest.approx([2.5e-4, 5e-4, 1e-3, 1e-3, 1e-4])
    with pytest.raises(InputError, match="warmup_steps"):
        StageConfig(warmup_steps=-1)
    assert paper.model.encoder.gru_hidden == 512 and paper.model.stage2_loss.offsets == 30.0
    cpu = load_run_config("cpu")
    assert cpu.body == "open-smpl"  # the benchmark's full body, whatever else shrinks
    assert 1024 <= cpu.data.n_points <= 2048 and cpu.train.stage2.offset_frames > 0
    # the learning fixes of RESULTS.md are on in cpu and off in paper
    assert cpu.lmm.whiten and cpu.lmm.root_relative and cpu.train.augment_yaw
    assert cpu.model.stage1_loss.motion_code > 0 and cpu.model.stage1_loss.root_rotation > 0
    assert cpu.model.encoder.pose_head == "rot6d" and paper.model.encoder.pose_head == "axis_angle"
    assert not (paper.lmm.whiten or paper.lmm.root_relative or paper.train.augment_yaw)
    assert paper.model.stage1_loss.rotations == paper.model.stage1_loss.motion_code == 0.0
    assert load_run_config("tiny").body == "open-smpl-lite"
    assert load_run_config("cpu", ["model.encoder.gru_hidden=256"]).model.encoder.gru_hidden == 256


def test_model_section_checks_run_on_override():
    with pytest.raises(InputError, match="temporal_encoder"):
        load_run_config("tiny", ["model.temporal_encoder=lstm"])
    with pytest.raises(InputError, match="batch_size must be >= 1"):
        load_run_config("tiny", ["train.stage1.batch_size=0"])


def test_cpu_parts_is_cpu_with_the_part_based_encoder():
    cpu, parts = load_run_config("cpu"), load_run_config("cpu-parts")
    differing = set(diff_configs(to_dict(cpu), to_dict(parts)))
    # the shipped model's per-frame PointNet widths, the part head and its two loss terms
    assert differing == {
        "model.encoder.frame_hidden",
        "model.encoder.frame_feature",
        "model.encoder.frame_pool_width",
        "model.encoder.part_head",
        "model.encoder.pose_from_frames",
        "model.encoder.part_head_hidden",
        "model.encoder.part_head_layers",
        "model.encoder.part_head_global",
        "train.stage0.max_minutes",
        "model.stage1_loss.point_parts",
        "model.stage1_loss.point_canonical",
        "model.stage2_loss.point_parts",
        "model.stage2_loss.point_canonical",
    }, differing
    assert parts.model.encoder.part_head and parts.model.stage1_loss.point_parts > 0
