# SAMe on Kubernetes: the routers as a StatefulSet, the cloud agent as a Deployment, one edge
# agent per bedside node (a DaemonSet on nodes labelled `same.bed`), and the recorder.
# The configs are those of the image (deploy/ is copied to /etc/same/deploy, the working
# directory); the `same-tls` Secret holds the CA, the router certificate and its key, and is
# mounted where the configs expect them:
#   kubectl create secret generic same-tls --from-file=deploy/tls/out -n same
# The recorder signs every recording with its Ed25519 key, held in the `same-recorder-key`
# Secret and mounted read-only for the pod's group only (mode 0440, fsGroup):
#   same deploy keygen --out keys && kubectl create secret generic same-recorder-key \
#     --from-file=recorder.key=keys/recorder.key -n same
# Keep keys/recorder.pub for the auditors (`same audit FILE --trust recorder.pub`).
# For production, regenerate deploy/zenoh/router-secure.json5 (`same deploy router-config`)
# with your own user dictionary, and mount it the same way.
apiVersion: v1
kind: Namespace
metadata:
  name: same
---
apiVersion: v1
kind: Service
metadata:
  name: same-router
  namespace: same
spec:
  clusterIP: None
  selector: { app: same-router }
  ports:
    - { name: zenoh-tls, port: 7448, targetPort: 7448 }
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: same-router
  namespace: same
spec:
  serviceName: same-router
  replicas: 2
  selector:
    matchLabels: { app: same-router }
  template:
    metadata:
      labels: { app: same-router }
    spec:
      containers:
        - name: router
          image: same:0.1
          args: ["--zenoh-config", "/etc/same/deploy/zenoh/router-secure.json5", "router"]
          ports: [{ containerPort: 7448, name: zenoh-tls }]
          volumeMounts:
            - { name: tls, mountPath: /etc/same/deploy/tls/out, readOnly: true }
      volumes:
        - { name: tls, secret: { secretName: same-tls } }
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: same-cloud
  namespace: same
spec:
  replicas: 1
  selector:
    matchLabels: { app: same-cloud }
  template:
    metadata:
      labels: { app: same-cloud }
    spec:
      containers:
        - name: cloud
          image: same:0.1
          args: ["--zenoh-config", "/etc/same/deploy/zenoh/secure/cloud.json5", "cloud", "--queue", "64"]
          env:
            - { name: SAME_ZENOH_CONNECT, value: "tls/same-router-0.same-router:7448,tls/same-router-1.same-router:7448" }
            - { name: SAME_MODELS_DIR, value: /var/lib/same/models }
          resources:
            requests: { cpu: "1", memory: 1Gi }
            limits: { memory: 2Gi }
          volumeMounts:
            - { name: tls, mountPath: /etc/same/deploy/tls/out, readOnly: true }
            - { name: models, mountPath: /var/lib/same/models }
      volumes:
        - { name: tls, secret: { secretName: same-tls } }
        - { name: models, emptyDir: {} }
---
apiVersion: apps/v1
kind: DaemonSet
metadata:
  name: same-edge
  namespace: same
spec:
  selector:
    matchLabels: { app: same-edge }
  template:
    metadata:
      labels: { app: same-edge }
    spec:
      # Only bedside nodes; each carries its site and bed as labels, read through the
      # downward API (kubectl label node NODE same.site=site-a same.bed=bed-1).
      nodeSelector: { same.bed/enabled: "true" }
      containers:
        - name: edge
          image: same:0.1
          command: ["/bin/sh", "-c"]
          args:
            - exec same --zenoh-config /etc/same/deploy/zenoh/secure/edge.json5 edge --site "$SAME_SITE" --bed "$SAME_BED" --bed-config /etc/same/deploy/edge/bed.json5
          env:
            - { name: SAME_ZENOH_CONNECT, value: "tls/same-router-0.same-router:7448" }
            - name: SAME_SITE
              valueFrom: { fieldRef: { fieldPath: "metadata.labels['same.site']" } }
            - name: SAME_BED
              valueFrom: { fieldRef: { fieldPath: "metadata.labels['same.bed']" } }
          resources:
            requests: { cpu: 500m, memory: 128Mi }
            limits: { memory: 300Mi }
          volumeMounts:
            - { name: tls, mountPath: /etc/same/deploy/tls/out, readOnly: true }
      volumes:
        - { name: tls, secret: { secretName: same-tls } }
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: same-recorder
  namespace: same
spec:
  replicas: 1
  selector:
    matchLabels: { app: same-recorder }
  template:
    metadata:
      labels: { app: same-recorder }
    spec:
      containers:
        - name: recorder
          image: same:0.1
          args: ["--zenoh-config", "/etc/same/deploy/zenoh/secure/recorder.json5", "record", "--out", "/var/lib/same/recordings", "--signing-key", "/etc/same/keys/recorder.key"]
          env:
            - { name: SAME_ZENOH_CONNECT, value: "tls/same-router-0.same-router:7448" }
          volumeMounts:
            - { name: tls, mountPath: /etc/same/deploy/tls/out, readOnly: true }
            - { name: recorder-key, mountPath: /etc/same/keys, readOnly: true }
            - { name: recordings, mountPath: /var/lib/same/recordings }
      securityContext: { fsGroup: 2000 }
      volumes:
        - { name: tls, secret: { secretName: same-tls } }
        # The signing key: group-readable only (0440 = 288), never world-readable.
        - { name: recorder-key, secret: { secretName: same-recorder-key, defaultMode: 288 } }
        - { name: recordings, persistentVolumeClaim: { claimName: same-recordings } }
