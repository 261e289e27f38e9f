"""Session-wide test configuration.

The real-browser tests run last: Playwright's sync API leaves an asyncio event loop running in
the main thread, after which nbclient (nbval, the exercise and grading tests) cannot start its own.
"""


def pytest_collection_modifyitems(session, config, items):
    browser = [it for it in items if "test_browser" in it.nodeid]
    if browser:
        rest = [it for it in items if "test_browser" not in it.nodeid]
        items[:] = rest + browser
