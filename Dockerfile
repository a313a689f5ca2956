# One image for every Flyalong service; compose.yaml picks the command.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY services ./services
COPY models ./models
COPY web ./web
RUN pip install --no-cache-dir .
# Installed (not editable), the package cannot find models/ beside itself: say where it is.
ENV FLYALONG_MODELS=/app/models
CMD ["flyalong", "--help"]
