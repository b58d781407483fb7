"""The package's version (its own module, so that the modules recording it need not import the package)."""
__version__ = "0.1.0"
