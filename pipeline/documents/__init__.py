"""The JSON contracts (pydantic): trial, subject and fit, simulate and simulation documents. Nothing runs here."""
