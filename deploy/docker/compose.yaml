# One site on one machine: a router, the cloud agent, the edge agent of bed-1, a recorder.
#   deploy/tls/make-test-ca.sh && docker compose -f deploy/docker/compose.yaml up
# The configs and the test certificates are mounted from the repository's deploy/ folder.
# Clients reach the router by its service name, so their configs' endpoint is overridden
# with SAME_ZENOH_CONNECT. (TLS then needs a router certificate for the name `router`.)
name: same
services:
  router:
    image: same:0.1
    command: ["--zenoh-config", "deploy/zenoh/router-secure.json5", "router"]
    volumes: ["../:/etc/same/deploy:ro"]
    ports: ["7448:7448"]
  cloud:
    image: same:0.1
    command: ["--zenoh-config", "deploy/zenoh/secure/cloud.json5", "cloud"]
    environment:
      SAME_ZENOH_CONNECT: "tls/router:7448"
      SAME_MODELS_DIR: /var/lib/same/models
    volumes: ["../:/etc/same/deploy:ro", "models:/var/lib/same/models"]
    depends_on: [router]
  edge-bed-1:
    image: same:0.1
    command:
      - "--zenoh-config"
      - "deploy/zenoh/secure/edge.json5"
      - "edge"
      - "--site"
      - "site-a"
      - "--bed"
      - "bed-1"
      - "--bed-config"
      - "deploy/edge/bed.json5"
    environment:
      SAME_ZENOH_CONNECT: "tls/router:7448"
    volumes: ["../:/etc/same/deploy:ro"]
    depends_on: [router]
  recorder:
    image: same:0.1
    # Signed with the key in the `recorder_key` secret (make it with
    # `same deploy keygen --out deploy/keys`; deploy/keys/recorder.key is mode 0600 and is
    # never committed); compose mounts it at /run/secrets/recorder_key.
    command: ["--zenoh-config", "deploy/zenoh/secure/recorder.json5", "record", "--out", "/var/lib/same/recordings", "--signing-key", "/run/secrets/recorder_key"]
    environment:
      SAME_ZENOH_CONNECT: "tls/router:7448"
    secrets: [recorder_key]
    volumes: ["../:/etc/same/deploy:ro", "recordings:/var/lib/same/recordings"]
    depends_on: [router]
secrets:
  recorder_key:
    file: ../keys/recorder.key
volumes:
  models: {}
  recordings: {}
