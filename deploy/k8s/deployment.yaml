# sscregd replicas sharing one PostgreSQL queue (config `store`) and one ReadWriteMany
# volume; a pod that dies leaves its job to the others after its lease. Resources from
# docs/BENCHMARKS.md: a street job peaks at 1.1 GB on 2 cores; the reference
# index takes ~68 B per kept point (a tiled reference is held within its budget, 4 GiB here).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sscregd
  labels: {app: sscregd}
spec:
  replicas: 2
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  selector:
    matchLabels: {app: sscregd}
  template:
    metadata:
      labels: {app: sscregd}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9464"
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      terminationGracePeriodSeconds: 60
      containers:
        - name: sscregd
          image: sscreg:latest
          args: ["--config", "/etc/sscreg/config/sscregd.yaml"]
          env:
            - name: PGPASSWORD
              valueFrom: {secretKeyRef: {name: sscregd-secret, key: pg-password}}
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
            - {name: dashboard, containerPort: 8080}
          # NOT_SERVING until the reference is loaded: ready only then; a large reference
          # may take minutes the first time (its cache is built), hence the startup probe.
          startupProbe:
            grpc: {port: 50051}
            periodSeconds: 10
            failureThreshold: 90
          readinessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 30
            failureThreshold: 3
          resources:
            requests: {cpu: "2", memory: 6Gi}
            limits: {memory: 10Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /var/lib/sscreg}
            - {name: config, mountPath: /etc/sscreg/config, readOnly: true}
            - {name: secret, mountPath: /etc/sscreg/secret, readOnly: true}
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: sscregd-data}
        - name: config
          configMap: {name: sscregd-config}
        - name: secret
          secret: {secretName: sscregd-secret, defaultMode: 0440}
        - name: tmp
          emptyDir: {}
