"""The HTML report (``disinfect report DIR``, also written by every ``disinfect run``) and the
one method -> colour mapping of the figures.

The browser tests open the report in Debian's headless Chromium through Selenium, with the
browser and chromedriver given by path (``/usr/bin/chromium``, ``/usr/bin/chromedriver``) so
Selenium Manager never downloads one. Without them the browser tests skip, except under
``CI`` (set by .ci/run's environment), where a missing browser is a failure: ``make test``
installs it (``make browser``).
"""

from __future__ import annotations

import itertools
import json
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from experiments.cli import main
from experiments.config import config_from_dict
from experiments.drawing import METHOD_COLORS, method_color
from experiments.report import REPORT_NAME, ReportError, write_report

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROME_FLAGS = (
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--window-size=1280,900",
)


# ----------------------------------------------------------------------------- colours
def _known_methods() -> list[str]:
    from agents import planner_names
    from experiments.config import LEARNERS

    names = [*planner_names(), *LEARNERS, "ppo", "dqn", "q-learning"]
    try:
        from agents import room_planner_names

        names += room_planner_names()
    except ImportError:  # the room planners are optional
        pass
    return list(dict.fromkeys(names))


def _lab(hex_color: str) -> np.ndarray:
    c = np.array([int(hex_color[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    c = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                  [0.0193, 0.1192, 0.9505]])
    x, y, z = m @ c / np.array([0.95047, 1.0, 1.08883])

    def f(t: float) -> float:
        return t ** (1 / 3) if t > 0.008856 else 7.787 * t + 16 / 116

    return np.array([116 * f(y) - 16, 500 * (f(x) - f(y)), 200 * (f(y) - f(z))])


def test_every_known_method_has_its_own_distinct_colour():
    names = _known_methods()
    assert len(names) >= 16
    missing = [n for n in names if n not in METHOD_COLORS]
    assert missing == []
    colors = {n: method_color(n) for n in names}
    assert all(re.fullmatch(r"#[0-9a-f]{6}", c) for c in colors.values())
    assert len(set(colors.values())) == len(names), colors
    # visually distinct: CIE76 distance in Lab >= 20 between any two (2.3 is "just noticeable")
    close = [(a, b) for a, b in itertools.combinations(names, 2)
             if np.linalg.norm(_lab(colors[a]) - _lab(colors[b])) < 20]
    assert close == []
    # the two pairs that shared a colour before
    assert method_color("dijkstra") != method_color("rrt*")
    assert method_color("astar") != method_color("q-learning")


def test_unknown_method_colour_is_deterministic_across_processes():
    names = ["my-planner", "csa/fast", "x"]
    here = [method_color(n) for n in names]
    assert all(re.fullmatch(r"#[0-9a-f]{6}", c) for c in here)
    # a hash of the name (sha256, not Python's per-process hash): these values in any process
    assert here == ["#cf0f0b", "#281bd6", "#cf0b92"]


def test_plots_colour_methods_by_the_mapping(tmp_path, monkeypatch):
    from matplotlib.colors import to_hex

    from disinfect_env.maps import get_map
    from experiments import plots

    grid = get_map("paper20")
    rows = [{"method": m, "success": True, "path_length": 29.0, "turns": 3, "seed": 0,
             "waypoints": [[0.5, 0.5], [5.5 + i, 9.5], [19.5, 19.5]]}
            for i, m in enumerate(("dijkstra", "rrt*", "astar", "q-learning"))]
    seen = {}
    orig = plots._save

    def grab(fig, path):
        for line in fig.axes[0].get_lines():
            if line.get_label() and line.get_label().split(" (")[0] in METHOD_COLORS:
                seen[line.get_label().split(" (")[0]] = to_hex(line.get_color())
        return orig(fig, path)

    monkeypatch.setattr(plots, "_save", grab)
    assert plots.plot_paths(rows, grid, tmp_path / "p.png") is not None
    assert seen == {m: method_color(m) for m in ("dijkstra", "rrt*", "astar", "q-learning")}


# ----------------------------------------------------------------------------- results dir
@pytest.fixture(scope="module")
def results_dir(tmp_path_factory) -> Path:
    """A real small run: astar, dijkstra and theta* on paper20, raw and adaptive, 1 seed."""
    from experiments.runner import run

    out = tmp_path_factory.mktemp("report") / "out"
    cfg = config_from_dict({"name": "report-test", "seeds": [0], "maps": ["paper20"],
                            "methods": ["astar", "dijkstra", "theta*"],
                            "executors": ["raw", "adaptive"]})
    run(cfg, out, workers=2, quiet=True)
    return out


@pytest.fixture(scope="module")
def report(results_dir) -> Path:
    csv_before = {n: (results_dir / n).read_bytes() for n in ("results.csv", "leaderboard.csv")}
    t0 = time.perf_counter()
    assert main(["report", str(results_dir)]) == 0  # draws the missing figures first
    print(f"report written in {time.perf_counter() - t0:.1f} s")
    for n, text in csv_before.items():  # the report leaves the tables alone
        assert (results_dir / n).read_bytes() == text
    return results_dir / REPORT_NAME


def test_report_is_one_self_contained_file(report, results_dir):
    text = report.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert (results_dir / "figures").is_dir()
    srcs = re.findall(r"<img [^>]*src=\"([^\"]*)\"", text)
    assert len(srcs) >= 3  # factorial, paths, metrics
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<link" not in text and not re.search(r"<script[^>]+src=", text)
    assert not re.search(r"(src|href)=\"(https?:)?//", text)
    assert "paper20: planner x executor" in text  # the factorial heat maps
    data = json.loads(re.search(r"<script id=\"viewer-data\" type=\"application/json\">"
                                r"(.*?)</script>", text, re.S).group(1))
    assert len(data["runs"]) == 6 and all(r["xy"] and r["v"] and r["dose"] for r in data["runs"])
    assert data["colors"]["astar"] == method_color("astar")
    assert report.stat().st_size < 2_000_000


def test_report_of_a_directory_that_is_not_a_results_directory(tmp_path, capsys):
    for bad in (tmp_path, tmp_path / "nope"):
        assert main(["report", str(bad)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("disinfect: error: "), err
        assert str(bad) in err[0] and "results directory" in err[0]
    with pytest.raises(ReportError, match="no rows/ directory"):
        write_report(tmp_path)
    assert not (tmp_path / REPORT_NAME).exists()


def test_run_writes_the_report_also_under_no_plots(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('name = "np"\nseeds = [0, 1]\nmaps = ["paper20"]\nmethods = ["astar"]\n'
                   'executors = ["raw"]\n')
    out = tmp_path / "o"
    assert main(["run", "--config", str(cfg), "--out", str(out), "--quiet", "--no-plots",
                 "--workers", "1", "--job-fn", "test_runner:fake_job"]) == 0
    assert f"report {out / REPORT_NAME}" in capsys.readouterr().out
    text = (out / REPORT_NAME).read_text()
    assert not (out / "figures").exists() and "<img" not in text and "--no-plots" in text
    assert 'id="leaderboard"' in text and "astar" in text


# ----------------------------------------------------------------------------- browser
@pytest.fixture(scope="module")
def browser():
    have = os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        have = False
    if not have:
        why = (f"needs {CHROMIUM} and {CHROMEDRIVER} (apt-get install chromium "
               "chromium-driver; `make browser`) and selenium")
        if os.environ.get("CI"):
            pytest.fail(f"CI is set and the browser is missing: {why}")
        pytest.skip(why)
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    profile = tempfile.TemporaryDirectory(prefix="report-chromium-")
    for flag in (*CHROME_FLAGS, f"--user-data-dir={profile.name}"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        profile.cleanup()


def _visible_values(driver, col: str) -> list[str]:
    return driver.execute_script(
        """var th=document.querySelector('#leaderboard th[data-col="'+arguments[0]+'"]');
        var i=th.cellIndex;
        return [].slice.call(document.querySelectorAll('#leaderboard tbody tr'))
          .filter(function(tr){return tr.style.display!=='none';})
          .map(function(tr){return tr.cells[i].getAttribute('data-v');});""", col)


def test_report_in_the_browser(report, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    d = browser
    d.get(report.resolve().as_uri())
    assert d.find_element(By.ID, "leaderboard")

    # every image has loaded
    WebDriverWait(d, 10).until(lambda d: d.execute_script(
        "return [].every.call(document.images, function(i){return i.complete;})"))
    sizes = d.execute_script(
        "return [].map.call(document.images, function(i){return i.naturalWidth;})")
    assert len(sizes) >= 3 and all(w > 0 for w in sizes), sizes

    # clicking a header sorts by it; clicking again reverses
    th = d.find_element(By.CSS_SELECTOR, '#leaderboard th[data-col="travel_time_s_mean"]')
    th.click()
    up = [float(v) for v in _visible_values(d, "travel_time_s_mean")]
    assert len(up) == 6 and up == sorted(up) and up[0] < up[-1]
    th.click()
    down = [float(v) for v in _visible_values(d, "travel_time_s_mean")]
    assert down == sorted(up, reverse=True)
    d.find_element(By.CSS_SELECTOR, '#leaderboard th[data-col="method"]').click()
    methods = _visible_values(d, "method")
    assert methods == sorted(methods)

    # typing in the filter hides the lines that do not match
    box = d.find_element(By.ID, "lb-filter")
    box.send_keys("adaptive")
    assert _visible_values(d, "executor") == ["adaptive"] * 3
    box.send_keys(" theta")
    assert _visible_values(d, "method") == ["theta*"]
    assert d.find_element(By.ID, "lb-count").text == "1 of 6 lines"
    box.clear()
    box.send_keys(" ")  # clear() sends no input event
    assert len(_visible_values(d, "method")) == 6
    Select(d.find_element(By.ID, "lb-method")).select_by_visible_text("dijkstra")
    assert _visible_values(d, "method") == ["dijkstra", "dijkstra"]
    Select(d.find_element(By.ID, "lb-method")).select_by_index(0)

    # the trajectory viewer draws the selected run
    runs = d.execute_script("return window.reportViewer.data.runs.map("
                            "function(r){return r.label;})")
    pick = runs.index("dijkstra / adaptive / paper20 / seed 0")
    Select(d.find_element(By.ID, "run-select")).select_by_value(str(pick))
    canvas = d.find_element(By.ID, "traj-canvas")
    assert canvas.get_attribute("data-run") == str(pick)
    assert int(canvas.get_attribute("data-segments")) > 50
    assert "dijkstra / adaptive" in d.find_element(By.ID, "run-title").text
    with_path = d.execute_script("return document.getElementById('traj-canvas').toDataURL();")
    changed = d.execute_script(
        """var V=window.reportViewer, k=arguments[0], c=document.getElementById('traj-canvas');
        var x=c.getContext('2d'), w=c.width, h=c.height;
        var a=x.getImageData(0,0,w,h).data, xy=V.data.runs[k].xy;
        V.data.runs[k].xy=null; V.draw(k); var b=x.getImageData(0,0,w,h).data;
        V.data.runs[k].xy=xy; V.draw(k);
        var n=0, coloured=0;
        for(var i=0;i<a.length;i+=4){
          if(Math.abs(a[i]-b[i])+Math.abs(a[i+1]-b[i+1])+Math.abs(a[i+2]-b[i+2])>60){n++;
            if(Math.max(a[i],a[i+1],a[i+2])-Math.min(a[i],a[i+1],a[i+2])>80)coloured++;}}
        return [n, coloured];""", pick)
    assert changed[0] > 300 and changed[1] > 300, changed  # the path: coloured pixels
    other = runs.index("astar / raw / paper20 / seed 0")
    Select(d.find_element(By.ID, "run-select")).select_by_value(str(other))
    assert d.execute_script("return document.getElementById('traj-canvas').toDataURL();") \
        != with_path

    # clicking a leaderboard line shows its first run
    d.find_element(By.CSS_SELECTOR, '#leaderboard tbody tr[data-method="theta*"]').click()
    chosen = int(Select(d.find_element(By.ID, "run-select")).first_selected_option
                 .get_attribute("value"))
    assert runs[chosen].startswith("theta* / ")
    errors = [e for e in d.get_log("browser") if e.get("level") == "SEVERE"]
    assert errors == []
