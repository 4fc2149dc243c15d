"""A pipeline as a dict is the YAML file's schema, validated by the same code."""
import copy

import numpy as np
import pytest

import reglab
from conftest import CAPTURE1, CAPTURE2, PIPELINES, small_pair

PAPER_BEST = {
    "reglab": 1,
    "name": "paper-best",
    "preprocess": [{"voxel_grid": {"leaf": "1cm"}}, {"normals": {"radius": "3cm"}}],
    "detector": {"iss3d": {"salient_radius": "6res", "non_max_radius": "4res"}},
    "descriptor": {"shot": {"radius": "4cm"}},
    "aligner": {"ransac": {"max_iterations": 50000, "inlier_threshold": "2cm", "seed": 42}},
    "refiner": {"icp_point_to_plane": {"max_correspondence_distance": "3cm", "max_iterations": 50}},
}


def yaml_text(d):
    """The same pipeline written by hand as a YAML file would be (block style)."""
    lines = ["reglab: 1", f"name: {d['name']}", "preprocess:"]
    for f in d["preprocess"]:
        (name, params), = f.items()
        lines.append(f"  - {name}: {{{', '.join(f'{k}: {v}' for k, v in params.items())}}}")
    for stage in ("detector", "descriptor", "aligner", "refiner"):
        (name, params), = d[stage].items()
        lines.append(f"{stage}: {{{name}: {{{', '.join(f'{k}: {v}' for k, v in params.items())}}}}}")
    return "\n".join(lines) + "\n"


def test_dict_equals_yaml(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(yaml_text(PAPER_BEST))
    src, tgt = reglab.read_cloud(CAPTURE2), reglab.read_cloud(CAPTURE1)
    a = reglab.Pipeline.from_yaml(f).register(src, tgt)
    b = reglab.Pipeline(PAPER_BEST).register(src, tgt)
    assert np.array_equal(a.T, b.T)
    assert (a.fitness, a.inlier_rmse, a.converged) == (b.fitness, b.inlier_rmse, b.converged)
    assert a.as_dict()["rmse_per_iteration"] == b.as_dict()["rmse_per_iteration"]


def test_dict_numbers_and_units_equal_text():
    """0.01 (a float), '1cm' and '10mm' are one length; 50 and '50' one int."""
    base = {"refiner": {"icp_point_to_point": {"max_correspondence_distance": "5cm", "max_iterations": 20}}}
    a, b, _ = small_pair(800)
    results = []
    for leaf, iters in ((0.01, 20), ("1cm", "20"), ("10mm", 20)):
        d = {"preprocess": [{"voxel_grid": {"leaf": leaf}}], **base}
        d["refiner"] = {"icp_point_to_point": {"max_correspondence_distance": "5cm", "max_iterations": iters}}
        results.append(reglab.Pipeline(d).register(a, b).T)
    assert all(np.array_equal(results[0], r) for r in results[1:])


@pytest.mark.parametrize("mutate, key, yaml_line", [
    (lambda d: d["refiner"]["icp_point_to_plane"].update(max_iteratons=5),
     "refiner.icp_point_to_plane.max_iteratons", "refiner: {icp_point_to_plane: {max_correspondence_distance: 3cm, "
                                                 "max_iterations: 50, max_iteratons: 5}}"),
    (lambda d: d["descriptor"]["shot"].update(radius="4 furlongs"), "descriptor.shot.radius",
     "descriptor: {shot: {radius: 4 furlongs}}"),
    (lambda d: d["aligner"]["ransac"].update(max_iterations=-3), "aligner.ransac.max_iterations",
     "aligner: {ransac: {max_iterations: -3, inlier_threshold: 2cm, seed: 42}}"),
    (lambda d: d.update(detector={"iss4d": {}}), "detector.iss4d", "detector: {iss4d: {}}"),
    (lambda d: d.update(refinr=d.pop("refiner")), "refinr", None),
])
def test_dict_errors_are_the_files(tmp_path, mutate, key, yaml_line):
    d = copy.deepcopy(PAPER_BEST)
    mutate(d)
    with pytest.raises(reglab.InputError) as from_dict:
        reglab.Pipeline(d)
    text = yaml_text(PAPER_BEST)
    if yaml_line is not None:
        stage = yaml_line.split(":")[0]
        text = "\n".join(yaml_line if line.startswith(stage + ":") else line for line in text.splitlines()) + "\n"
    else:
        text = text.replace("refiner:", "refinr:")
    f = tmp_path / "p.yaml"
    f.write_text(text)
    with pytest.raises(reglab.InputError) as from_file:
        reglab.Pipeline.from_yaml(f)
    e, g = from_dict.value, from_file.value
    assert e.message == g.message and e.fix == g.fix  # the same validation, the same words
    assert e.key == key and e.file == "<dict>" and e.line is None
    assert g.file == str(f) and g.line >= 1 and g.column >= 1 and g.key is None
    assert str(e).startswith(f"<dict> at {key}: {e.message}")
    assert str(g).startswith(f"{f}:{g.line}:{g.column}: {g.message}")
    assert isinstance(e, ValueError)


def test_dict_type_errors():
    with pytest.raises(TypeError, match="refiner.icp_point_to_plane.max_iterations: a set"):
        reglab.Pipeline({"refiner": {"icp_point_to_plane": {"max_iterations": {5}}}})
    with pytest.raises(TypeError, match="expected a dict"):
        reglab.Pipeline("pipelines/default.yaml")
    with pytest.raises(reglab.InputError, match="neither coarse alignment nor a refiner"):
        reglab.Pipeline({"preprocess": [{"voxel_grid": {"leaf": "1cm"}}]})


def test_default_and_file_pipelines():
    p = reglab.Pipeline.default()
    assert p.name == "default" and p.has_coarse
    q = reglab.Pipeline.from_yaml(PIPELINES / "paper-best.yaml")
    assert q.file.endswith("paper-best.yaml") and "icp_point_to_plane" in repr(q)
    assert not reglab.Pipeline({"refiner": "icp_point_to_point"}).has_coarse
