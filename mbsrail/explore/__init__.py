"""``mbsrail explore``: a local web app to move the lateral suspension and the speed and watch the
ride indices, the spectra and the stability follow (issue 20, item 3).

Library: Bokeh's server (bokeh 3.9.2; 3.10 needs Python >= 3.12, the project supports 3.11). Chosen
over Panel because Panel is a layer on top of the same Bokeh server: it adds nine packages to
bokeh's three (param, pyviz_comms, panel-material-ui, markdown plugins ...; ``pip install
--dry-run``), and a slider move still travels Bokeh's websocket as the same document patch, with
Panel's param watchers on top, so it cannot be faster. Measured with bokeh alone
(tests/test_explore.py): the server's update dominates the slider-to-panel time (the frequency
engine and the linear stability, see :mod:`mbsrail.explore.compute`), the browser's patch and
re-render add a few ms. Plain Bokeh also serves its JavaScript itself: no CDN, no network.

Modules: :mod:`.compute` (the numbers, through :func:`mbsrail.simulate` and :func:`mbsrail.linearize`),
:mod:`.app` (the page), :mod:`.cli` (options, the server, exit codes).
"""
