# spall with persistent models and datasets. The admin token comes from an env file:
#   echo "SPALL_ADMIN_TOKEN=$(openssl rand -hex 32)" > spall.env
#   docker compose up -d
services:
  spall:
    build: .
    image: spall:latest
    ports:
      - "8080:8080"
    env_file:
      - spall.env
    environment:
      SPALL_ADDR: 0.0.0.0:8080
      SPALL_MODELS_DIR: /var/lib/spall/models
      SPALL_DATA_DIR: /var/lib/spall/data
      SPALL_LOG_FORMAT: json
    volumes:
      # First start: the named volume is filled from the image, so the shipped default model is kept.
      - spall-models:/var/lib/spall/models
      - spall-data:/var/lib/spall/data
    stop_grace_period: 30s
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/readyz"]
      interval: 15s
      timeout: 3s
      retries: 3
      start_period: 10s

volumes:
  spall-models:
  spall-data:
