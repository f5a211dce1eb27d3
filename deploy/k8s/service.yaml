apiVersion: v1
kind: Service
metadata:
  name: sscregd
  labels: {app: sscregd}
spec:
  selector: {app: sscregd}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, appProtocol: grpc}
    - {name: metrics, port: 9464, targetPort: metrics}
    - {name: dashboard, port: 8080, targetPort: dashboard}
