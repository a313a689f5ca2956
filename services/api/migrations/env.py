"""Alembic's entry point: the API passes its own connection (services.api.db.migrate); the
alembic command line builds one from FLYALONG_DATABASE_URL (or the default SQLite file)."""

from __future__ import annotations

from alembic import context
from sqlalchemy import create_engine

from services.api.config import load_api_config
from services.api.models import Base

config = context.config


def run() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _migrate(connection)
        return
    url = config.get_main_option("sqlalchemy.url") or load_api_config().database_url
    engine = create_engine(url)
    with engine.begin() as conn:
        _migrate(conn)
    engine.dispose()


def _migrate(connection) -> None:
    context.configure(connection=connection, target_metadata=Base.metadata,
                      render_as_batch=connection.dialect.name == "sqlite", compare_type=True)
    with context.begin_transaction():
        context.run_migrations()


if context.is_offline_mode():
    context.configure(url=config.get_main_option("sqlalchemy.url") or load_api_config().database_url,
                      target_metadata=Base.metadata, literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()
else:
    run()
