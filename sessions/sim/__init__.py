"""The simulator, one module per idea (public face: :mod:`sessions.synthetic`; models: ``docs/simulator.md``).

``seeds`` (random streams), ``physics`` (gravity), ``field_terms`` and ``corridor`` (the field),
``survey`` (the bar survey), ``person`` and ``route`` (who walks where), ``gait`` (the walker's
constants), and the walk's phases ``timeline`` → ``trajectory`` → ``steps`` → ``attitude`` → ``forces``
→ ``sensors``, run in order by ``walk.simulate_walk``.
"""
