"""`lab bench train --actors`: bad worker counts and addresses are one line, before any start
(the rows themselves go through `lab.nts.trainer.make_loop`, tested in tests/nts)."""

from lab.cli import main


def test_bench_train_actors_rejects_bad_settings(capsys):
    assert main(["bench", "train", "--actors", "0", "2"]) == 2
    assert "--actors must be in [1, 64]" in capsys.readouterr().err
    assert main(["bench", "train", "--actors", "2", "--ray-address", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "no Ray cluster reachable at 127.0.0.1:1" in err and "Traceback" not in err
