from twistwalk.hzd.plots import plot_phase_portrait


def test_phase_portrait_is_written(gait, tmp_path):
    path = plot_phase_portrait(
        gait,
        tmp_path / "portrait.png",
        transients=[(gait.orbit_theta_rad, 0.9 * gait.orbit_theta_dot_rad_s)],
    )
    assert path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
