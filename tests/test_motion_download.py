"""CMU download against a local HTTP server in a thread."""

from __future__ import annotations

import functools
import http.server
import threading

import pytest

from h4d.motion.download import DownloadError, download_cmu


MINI_ASF = """:version 1.10
:name mini
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name lfemur
     direction 0 -1 0
     length 7
     axis 0 0 0 XYZ
    dof rx ry rz
  end
:hierarchy
  begin
    root lfemur
  end
"""


@pytest.fixture
def server(tmp_path):
    site = tmp_path / "site" / "07"
    site.mkdir(parents=True)
    (site / "07.asf").write_text(MINI_ASF)
    (site / "07_01.amc").write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 0 0 0 0 0\nlfemur 10 0 0\n")
    (site / "07_02.amc").write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 1 1 0 0 0\nlfemur 20 0 0\n")
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(tmp_path / "site"))
    handler.log_message = lambda *a: None
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


def test_downloads_until_first_missing_trial(server, tmp_path):
    dest = tmp_path / "data"
    paths = download_cmu(["7"], dest, base_url=server)
    names = sorted(p.name for p in paths)
    assert names == ["07.asf", "07_01.amc", "07_02.amc"]
    assert (dest / "cmu/asfamc/07/07_02.amc").read_text() == (tmp_path / "site/07/07_02.amc").read_text()
    # A second run keeps what is there.
    assert download_cmu(["07"], dest, base_url=server) == []


def test_explicit_missing_trial_is_an_error(server, tmp_path):
    with pytest.raises(DownloadError, match="07_05.amc"):
        download_cmu(["07"], tmp_path, trials=["07_05"], base_url=server)


def test_offline_error_is_clear(tmp_path):
    with pytest.raises(DownloadError, match="offline"):
        download_cmu(["01"], tmp_path, base_url="http://127.0.0.1:9", timeout=2)


def test_cli_data_download_cmu(server, tmp_path, capsys):
    from h4d.cli.main import main

    dest = tmp_path / "cli"
    assert main(["data", "download", "cmu", "--subjects", "07", "--dest", str(dest), "--base-url", server]) == 0
    assert (dest / "cmu/asfamc/07/07_01.amc").is_file()
    assert "downloaded 3 files" in capsys.readouterr().out


def test_a_download_that_does_not_parse_is_not_kept(server, tmp_path):
    site = tmp_path / "site" / "07"
    (site / "07_02.amc").write_text("<html>503 Service Unavailable</html>\n")
    dest = tmp_path / "data"
    with pytest.raises(DownloadError, match="07_02.amc: the download is not a valid AMC file"):
        download_cmu(["07"], dest, base_url=server)
    folder = dest / "cmu" / "asfamc" / "07"
    assert sorted(p.name for p in folder.iterdir()) == ["07.asf", "07_01.amc"]  # nothing half-written
    (site / "07.asf").write_text("<html>not found</html>")
    with pytest.raises(DownloadError, match="not a valid ASF"):
        download_cmu(["07"], tmp_path / "other", base_url=server)
