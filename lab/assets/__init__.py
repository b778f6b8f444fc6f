"""What the lab ships and needs at run time, inside the package so that an installed lab
(a wheel, ``pip install git+...``) has them too: ``checkpoints/`` (the trained NTS agents and
the learned pose estimator) and ``scenes/`` (the bundled scenes). Found through
`importlib.resources` (`lab.paths`)."""
