"""Alembic migrations of the API's database (`alembic -c services/api/alembic.ini ...`)."""
