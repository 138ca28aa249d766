# Scrape a `hamlet serve` running next to Prometheus (metrics port 9464 by default).
global:
  scrape_interval: 5s
scrape_configs:
  - job_name: hamlet
    static_configs:
      - targets: ["localhost:9464"]
