# FLYALONG_CONFIG of a service (or an operator's CLI, an observer) across hosts: a TLS client of
# the router with its username. The password comes from FLYALONG_ZENOH_PASSWORD (not kept in
# this file); the username from FLYALONG_ZENOH_USER (flyalong-service, flyalong-operator or
# flyalong-observer: deploy/bus/acl.yaml says what each may do).
mode: client
connect: ["tls/router:7447"]
zenoh:
  transport/link/tls/root_ca_certificate: /etc/flyalong/certs/ca.pem
