# FLYALONG_CONFIG of the router across hosts, with TLS, passwords and access control.
# `flyalong router --listen tls/0.0.0.0:7447`. Paths: the certificates and the password file
# the deployment mounts at /etc/flyalong (docs/security.md says how to make them).
mode: router
connect: []
zenoh:
  transport/link/tls/listen_certificate: /etc/flyalong/certs/router.pem
  transport/link/tls/listen_private_key: /etc/flyalong/certs/router.key
  transport/link/tls/root_ca_certificate: /etc/flyalong/certs/ca.pem
  transport/auth/usrpwd/dictionary_file: /etc/flyalong/users.txt
  # Who may do what (enforced here, at the router). Subjects are the usernames above; what is
  # not allowed is denied. Key expressions assume the prefix `flyalong` (FLYALONG_PREFIX).
  access_control:
    enabled: true
    default_permission: deny
    rules:
      - id: everything
        permission: allow
        flows: [ingress, egress]
        messages: [put, delete, declare_subscriber, query, declare_queryable, reply, liveliness_token,
                   declare_liveliness_subscriber, liveliness_query]
        key_exprs: ["flyalong/**"]
      - id: read
        permission: allow
        flows: [ingress, egress]
        messages: [declare_subscriber, declare_liveliness_subscriber, liveliness_query]
        key_exprs: ["flyalong/**"]
      - id: receive
        permission: allow
        flows: [egress]
        messages: [put, liveliness_token]
        key_exprs: ["flyalong/**"]
      - id: submit-and-cancel
        permission: allow
        flows: [ingress]
        messages: [put]
        key_exprs: ["flyalong/missions/*/spec", "flyalong/missions/*/cancel"]
    subjects:
      - id: services
        usernames: [flyalong-service]
      - id: operators
        usernames: [flyalong-operator]
      - id: observers
        usernames: [flyalong-observer]
    policies:
      - rules: [everything]
        subjects: [services]
      - rules: [read, receive, submit-and-cancel]
        subjects: [operators]
      - rules: [read, receive]
        subjects: [observers]
