# The dashboard's browser libraries, as pinned by web/package-lock.json (no CDN at run time).
FROM node:20-slim AS web
WORKDIR /web
COPY web/package.json web/package-lock.json web/vendor.mjs ./
RUN npm ci --no-audit --no-fund && node vendor.mjs

# The compiled core (native/), built against the pin wheel as `make install` builds it.
FROM python:3.11-slim AS native
RUN apt-get update && apt-get install -y --no-install-recommends g++ && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY services ./services
COPY native ./native
RUN pip install --no-cache-dir -e '.[native]' && python native/build.py

# One image for every Flyalong service; compose.yaml picks the command.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY services ./services
COPY models ./models
COPY web/public ./web/public
COPY --from=web /web/public/vendor ./web/public/vendor
RUN pip install --no-cache-dir .
# The same base image and pip: the wheels' prefix the extension was linked against is where it
# was in the build stage.
COPY --from=native /app/services/native/_native.so /usr/local/lib/python3.11/site-packages/services/native/
# Installed (not editable), the package cannot find models/ and the dashboard beside itself: say
# where they are.
ENV FLYALONG_MODELS=/app/models
ENV FLYALONG_WEB=/app/web/public
CMD ["flyalong", "--help"]
