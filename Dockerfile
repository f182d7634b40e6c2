# qball-gcs ground-station companion. Build: docker build -t qball-gcs .
# Run against a vehicle on the host: docker run --rm --network host qball-gcs connect udp:127.0.0.1:14550
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY qball_gcs ./qball_gcs
COPY sitl ./sitl
COPY configs ./configs
RUN pip install --no-cache-dir .
ENTRYPOINT ["qball-gcs"]
CMD ["--help"]
