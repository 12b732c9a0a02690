"""The viser web viewer of seated postures (``posture view``).

- ``app``: ``ViewerApp`` (start/stop, one ``Session`` per browser) and ``main(source, host, port)``.
- ``scene``: the manikin from the skeleton's segment table, posed by forward kinematics;
  markers, residuals, contact arrows, the vehicle package, seat/cabin meshes.
- ``panels``: the tabs Trial / Knowledge base / Vibration / Gap and the playback clock.
- ``export``: PNG of the view, GLB of the posed manikin, MP4 of a trial.
- ``results``: tolerant reading of results folders and kb files.
- ``commands``: the ``posture view`` subcommand.

Nothing is imported here, so ``import viewer`` stays cheap.
"""
