"""Cross-package wiring: the one place that knows every package (``recorder → sessions ← localizer ←
viewer``; nothing below imports this).

- :mod:`magloc_app.demo` — ``magloc demo``: the emulator, the recorder, the localizer and the viewer;
- :mod:`magloc_app.walk_view` — ``magloc walk --view SURVEY``: the recorder's walk followed live in the
  viewer;
- :mod:`magloc_app.bench` — ``magloc bench``: the localizer's and the Xbus decoder's benchmarks.
"""
