"""Generated stubs: the ``hamlet`` proto package."""
