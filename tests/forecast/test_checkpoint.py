"""Weight files: our format, the Social-STGCNN reference importer, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from crowdnav_geo.errors import CheckpointError
from crowdnav_geo.forecast import make_forecaster
from crowdnav_geo.forecast.checkpoint import (
    import_reference_state_dict,
    read_weights,
    write_weights,
)
from crowdnav_geo.forecast.gnn_forecaster import deploy_weights_path
from crowdnav_geo.forecast.graphs import GraphConfig
from crowdnav_geo.forecast.network import SocialSTGCNN


def reference_state_dict(seed: int = 0) -> dict[str, torch.Tensor]:
    """A Social-STGCNN state dict built from PAPER.md's key names and the reference shapes."""
    g = torch.Generator().manual_seed(seed)

    def bn(prefix: str, channels: int) -> dict[str, torch.Tensor]:
        return {
            f"{prefix}.weight": torch.rand(channels, generator=g),
            f"{prefix}.bias": torch.rand(channels, generator=g),
            f"{prefix}.running_mean": torch.rand(channels, generator=g),
            f"{prefix}.running_var": torch.rand(channels, generator=g) + 0.5,
            f"{prefix}.num_batches_tracked": torch.tensor(7),
        }

    def conv(prefix: str, out: int, inp: int, kh: int, kw: int) -> dict[str, torch.Tensor]:
        return {
            f"{prefix}.weight": torch.randn(out, inp, kh, kw, generator=g) * 0.1,
            f"{prefix}.bias": torch.randn(out, generator=g) * 0.1,
        }

    sd: dict[str, torch.Tensor] = {}
    sd |= conv("st_gcns.0.gcn.conv", 5, 2, 1, 1)
    sd |= bn("st_gcns.0.tcn.0", 5)
    sd["st_gcns.0.tcn.1.weight"] = torch.tensor([0.2])
    sd |= conv("st_gcns.0.tcn.2", 5, 5, 3, 1)
    sd |= bn("st_gcns.0.tcn.3", 5)
    sd |= conv("st_gcns.0.residual.0", 5, 2, 1, 1)
    sd |= bn("st_gcns.0.residual.1", 5)
    sd["st_gcns.0.prelu.weight"] = torch.tensor([0.3])
    sd |= conv("tpcnns.0", 12, 8, 3, 3)
    for k in range(1, 5):
        sd |= conv(f"tpcnns.{k}", 12, 12, 3, 3)
    sd |= conv("tpcnn_ouput", 12, 12, 3, 3)
    for k in range(5):
        sd[f"prelus.{k}.weight"] = torch.tensor([0.25 + 0.01 * k])
    return sd


def test_reference_state_dict_has_7563_parameters() -> None:
    sd = reference_state_dict()
    params = sum(v.numel() for k, v in sd.items() if "running" not in k and "num_batches" not in k)
    assert params == 7563


def test_importer_drops_unused_layer_and_loads(tmp_path: Path) -> None:
    sd = reference_state_dict()
    imported = import_reference_state_dict(sd)
    assert not any(k.startswith(("tpcnns.4.", "prelus.4.")) for k in imported)
    assert len(imported) == len(sd) - 3
    path = tmp_path / "val_best.pth"
    torch.save(sd, path)
    model, graph = read_weights(path)
    assert graph == GraphConfig()
    assert torch.equal(model.tpcnns[0].weight, sd["tpcnns.0.weight"])
    assert torch.equal(model.st_gcns[0].tcn[0].running_var, sd["st_gcns.0.tcn.0.running_var"])
    assert not model.training
    forecaster = make_forecaster("gnn", checkpoint=path)
    assert forecaster.predict(torch.randn(8, 3, 2).cumsum(0).numpy()).mean.shape == (12, 3, 2)


def test_roundtrip_of_our_format(tmp_path: Path) -> None:
    model = SocialSTGCNN(generator=torch.Generator().manual_seed(1))
    graph = GraphConfig(graph="view_thresh", kernel="exp", view_threshold=3.0)
    write_weights(tmp_path / "w.pt", model, graph)
    loaded, loaded_graph = read_weights(tmp_path / "w.pt")
    assert loaded_graph == graph
    for key, value in model.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key


def test_other_architecture_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "other.pth"
    torch.save(torch.nn.Linear(3, 4).state_dict(), path)
    with pytest.raises(CheckpointError, match=r"not a Social-STGCNN checkpoint.*missing keys"):
        read_weights(path)


def test_wrong_shape_is_rejected(tmp_path: Path) -> None:
    sd = reference_state_dict()
    sd["tpcnns.0.weight"] = torch.zeros(12, 5, 3, 3)
    torch.save(sd, tmp_path / "bad.pth")
    with pytest.raises(CheckpointError, match=r"tpcnns.0.weight has shape \(12, 5, 3, 3\)"):
        read_weights(tmp_path / "bad.pth")


def test_corrupt_and_missing_files_are_rejected(tmp_path: Path) -> None:
    good = tmp_path / "good.pt"
    write_weights(good, SocialSTGCNN(), GraphConfig())
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(good.read_bytes()[:500])
    with pytest.raises(CheckpointError, match=r"corrupt\.pt: cannot read checkpoint"):
        read_weights(corrupt)
    with pytest.raises(CheckpointError, match="no such checkpoint file"):
        read_weights(tmp_path / "missing.pt")
    nan = reference_state_dict()
    nan["tpcnn_ouput.bias"][0] = float("nan")
    torch.save(nan, tmp_path / "nan.pth")
    with pytest.raises(CheckpointError, match="NaN or inf"):
        read_weights(tmp_path / "nan.pth")


def test_pickled_objects_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "pickle.pt"
    torch.save({"format": "crowdnav-geo/social-stgcnn", "model": SocialSTGCNN()}, path)
    with pytest.raises(CheckpointError, match="cannot read checkpoint"):
        read_weights(path)


def test_deploy_weights_ship_and_load() -> None:
    path = deploy_weights_path()
    assert path.is_file() and (path.parent / "card.json").is_file()
    model, graph = read_weights(path)
    assert graph == GraphConfig()
    assert not model.training
