"""``mbsrail explore``: a local web app to move the lateral suspension and the speed and watch the
ride indices, the spectra and the stability follow (issue 20, item 3).

Library: Bokeh's own server (bokeh 3.9.2: 3.10 needs Python >= 3.12, the project supports 3.11),
not Panel, on both counts the choice was to be made on:

* dependencies: bokeh adds three packages to the venv (bokeh, narwhals, xyzservices; tornado,
  Jinja2, contourpy, pillow, pandas, PyYAML are there already), Panel 1.9.6 nine (the same three and
  param, pyviz_comms, panel-material-ui, markdown, linkify-it-py, mdit-py-plugins), by
  ``pip install --dry-run --report``;
* latency: Panel runs on the same Bokeh server and websocket and adds its param watchers and panes
  on top. Measured (tools/bench_explore_libraries.py, the same one-slider app in both, headless
  Chromium, 2-core machine at load average ~7, 2026-12-21): slider to shown text, medians of
  8-30 moves over three runs, 23-61 ms with Bokeh and 76-93 ms with Panel with no compute (Panel
  slower in every run); 59-76 ms against 111-114 ms with 40 eigenvalue problems of the vehicle's
  size per move.

Bokeh's server also serves BokehJS itself: the page needs no CDN and no network.

Response time of the explorer itself (tests/commands/test_explore.py prints it): the server computes the
frequency engine's panels (median 12-35 ms) and sends them, then the stability panels (22-57 ms;
a few ms when only the speed moves: the speed family is cached per suspension). In the browser,
median over 12 moves: the new r.m.s. shows 53-84 ms after the slider move and every panel
102-182 ms after at load average 3.9-4.8 on the 2-core machine; 120-170 ms and 320-700 ms at load
7-11, where Chromium's software rendering of the two figures waits for the CPU. So the < 100 ms
goal holds for the r.m.s. on a machine that is not saturated, not for the last panel.

Modules: :mod:`.compute` (the numbers, through :func:`mbsrail.simulate` and :func:`mbsrail.linearize`),
:mod:`.app` (the page), :mod:`.cli` (options, the server, exit codes).
"""
