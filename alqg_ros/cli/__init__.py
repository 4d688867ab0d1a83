"""The ``alqg`` command line."""
