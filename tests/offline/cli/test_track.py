"""`racer track show`: a picture of a track, and one-line errors."""

import cv2

from onboard.cli import main


def test_track_show_writes_a_picture_with_a_path(tmp_path, capsys):
    path_csv = tmp_path / "path.csv"
    path_csv.write_text("x,y\n0,0\n5,0.2\n10,1\n")
    out = tmp_path / "track.png"
    assert (
        main(
            ["track", "show", "-90,45", "--noise", "--seed", "1", "--path", str(path_csv), "--out", str(out)]
        )
        == 0
    )
    image = cv2.imread(str(out))
    assert image is not None and image.shape[0] > 200 and image.shape[1] > 200
    # Both marker colours are drawn (matplotlib's tab:blue and tab:orange, BGR).
    blue = ((abs(image[..., 0].astype(int) - 180) < 20) & (abs(image[..., 2].astype(int) - 31) < 20)).sum()
    orange = ((abs(image[..., 2].astype(int) - 255) < 10) & (abs(image[..., 1].astype(int) - 127) < 20)).sum()
    assert blue > 100 and orange > 100
    assert capsys.readouterr().out.strip() == str(out)


def test_bad_spec_and_missing_path_are_one_line_errors(tmp_path, capsys):
    assert main(["track", "show", "90,zig", "--out", str(tmp_path / "x.png")]) != 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'zig'" in err and err.startswith("racer track: error:")
    assert main(["track", "show", "left", "--path", str(tmp_path / "none.csv")]) != 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "none.csv" in err
    assert not (tmp_path / "x.png").exists()
