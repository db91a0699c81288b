def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "onpolicy_landscape: needs the on-policy landscapes of crates/landscape (V(s), Q(s,·) and "
        "Huber critic losses, PPO's and A2C's actor losses, the trust-region grids); "
        "deselect with -m 'not onpolicy_landscape' on a build without them",
    )
