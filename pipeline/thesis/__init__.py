"""Reproductions of the thesis's chapters (Chapter 3 models, Table 4.8, Table 5.1): research, not the product."""
