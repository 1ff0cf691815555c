"""One router per resource; `ROUTERS` is what the app includes."""

from api.routes import health, metrics, page, plans, scenarios, terrain

ROUTERS = (plans.router, scenarios.router, health.router, metrics.router, page.router,
           terrain.router)
