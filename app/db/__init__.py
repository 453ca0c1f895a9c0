"""The service's database: SQLAlchemy 2 models (`models`), engine and sessions (`engine`),
Alembic migrations (`migrate`, scripts in the top-level `migrations/`)."""
