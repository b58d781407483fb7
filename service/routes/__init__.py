"""The API's routers, one per resource: jobs, a job's result files, the service itself."""
