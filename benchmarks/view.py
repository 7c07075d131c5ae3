"""Sizes and times of ``cyclo-cosim view`` pages: the 360 s mission, and a 10 000-run table.

    python benchmarks/view.py [--no-browser]

1. Runs scenarios/mission.toml (360 s at 0.02 s: 18 001 rows x 39 signals) into a temporary
   directory and writes its view at several ``--max-points`` settings (3000 is the default):
   page size in MB, the part that is plotly.js, and the time to build the page.
2. A 10 000-run sweep page: the summary of a real 40-run Monte Carlo sweep of
   scenarios/examples/demo_chain.toml, its rows repeated to 10 000 (run numbers renumbered; a
   table of that size, not a real sweep's values), page size and build time.
3. With Debian's chromium (and Playwright) present: the time from navigation to the page's
   ``load`` event and to the first table/plots drawn, the second of two loads (the first one
   pays chromium's one-off compile of plotly.js, reported too).
"""
import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cyclo_cosim import paths
from cyclo_cosim.results import view
from cyclo_cosim.results.view_sweep import sweep_page

CHROMIUM = Path("/usr/bin/chromium")


def mb(n):
    return f"{n / 1e6:.2f}"


def open_times(pages):
    """{page: (first load s, second load s)} in headless chromium; None without it."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    if not CHROMIUM.exists():
        return None
    out = {}
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        for name, (path, selector) in pages.items():
            times = []
            for _ in range(2):
                pg = b.new_page(viewport={"width": 1400, "height": 1000})
                pg.set_default_timeout(300_000)
                t0 = time.perf_counter()
                pg.goto(path.resolve().as_uri())
                pg.wait_for_selector(selector)
                times.append(time.perf_counter() - t0)
                pg.close()
            out[name] = times
        b.close()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-browser", action="store_true")
    args = ap.parse_args()
    import plotly.offline

    js = len(plotly.offline.get_plotlyjs().encode())
    tmp = Path(tempfile.mkdtemp(prefix="view_bench."))
    try:
        cc = [sys.executable, "-m", "cyclo_cosim"]
        subprocess.run(cc + ["mission", "-o", str(tmp / "m"), "--no-plots", "--no-view", "-q"],
                       check=True, stdout=subprocess.DEVNULL)
        runs = view.load_runs([tmp / "m" / "mission.csv"])
        from cyclo_cosim.cli.view import _mission_extras
        extras = _mission_extras(runs)
        csv_mb = (tmp / "m" / "mission.csv").stat().st_size
        print(f"mission: {len(runs[0].df)} rows x {len(runs[0].df.columns) - 1} signals, "
              f"CSV {mb(csv_mb)} MB; plotly.js inlined: {mb(js)} MB")
        print("| max points per signal | page MB | data MB (page - plotly.js) | build s |")
        print("|---:|---:|---:|---:|")
        for n in (1000, 3000, 10000, 20000):
            t0 = time.perf_counter()
            page = view.run_page(runs, extras, max_points=n)
            dt = time.perf_counter() - t0
            size = len(page.encode())
            if n == view.MAX_POINTS:
                view.write(tmp / "mission.html", page)
            print(f"| {n}{' (default)' if n == view.MAX_POINTS else ''} | {mb(size)} | "
                  f"{mb(size - js)} | {dt:.2f} |")

        sw = tmp / "sw"
        subprocess.run(cc + ["sweep", str(paths.SCENARIO_DIR / "examples" / "demo_chain.toml"),
                             "--param", "gain.k=1:3", "--param", "lag.tau=0.02:0.2",
                             "--samples", "40", "--metric", "final,max", "--workers", "1",
                             "--no-keep-csv", "--no-view", "-q", "-o", str(sw)],
                       check=True, stdout=subprocess.DEVNULL)
        import pandas as pd
        df = pd.read_csv(sw / "summary.csv")
        big = pd.concat([df] * (10_000 // len(df)), ignore_index=True)
        big["run"] = range(len(big))
        big.to_csv(sw / "summary.csv", index=False)
        t0 = time.perf_counter()
        page = sweep_page(sw)
        dt = time.perf_counter() - t0
        view.write(tmp / "sweep.html", page)
        print(f"\nsweep table: {len(big)} runs x {len(big.columns)} columns: page "
              f"{mb(len(page.encode()))} MB, built in {dt:.2f} s")

        if not args.no_browser:
            t = open_times({"mission": (tmp / "mission.html",
                                        "#signals .scatterlayer .trace path.js-line"),
                            "sweep 10 000": (tmp / "sweep.html", "#runs tbody tr")})
            if t is None:
                print("\n(no chromium/playwright: open times not measured)")
            else:
                print("\n| page | first load s (compiles plotly.js) | second load s |")
                print("|---|---:|---:|")
                for name, (a, b) in t.items():
                    print(f"| {name} | {a:.2f} | {b:.2f} |")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
