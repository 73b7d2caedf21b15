import json

from hdes.cli import main


def test_models_table_lists_every_model(capsys):
    assert main(["models", "--sizes", "64x64"]) == 0
    out = capsys.readouterr().out
    for name in ["hdesnet", "fastdepth", "espnet", "lednet", "liteseg", "dfanet"]:
        assert f"| {name} " in out
    assert "GMACs 64x64" in out


def test_models_json(capsys):
    assert main(["models", "--json", "--sizes", "64x64,64x96"]) == 0
    rows = json.loads(capsys.readouterr().out)
    hdesnet = next(r for r in rows if r["name"] == "hdesnet")
    assert hdesnet["output_hw"] == {"64x64": [32, 32], "64x96": [32, 48]}
    assert hdesnet["parameters"] > 3e6 and hdesnet["gmacs"]["64x64"] > 0


def test_bad_size_is_one_clear_error(capsys):
    assert main(["models", "--sizes", "big"]) == 2
    assert "size 'big' is not HxW" in capsys.readouterr().err
