"""The World: entities, their components, the scene hierarchy, and ordered systems.

Entities are ints with a name. Components are plain objects (dataclasses), at
most one of each type per entity. Systems are objects with ``update(world, dt)``
run in ascending ``order``; equal orders run in the order they were added."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Protocol, TypeVar

from twin.errors import TwinError

T = TypeVar("T")


class EcsError(TwinError):
    """Misuse of the World: unknown entity, duplicate or missing component, cycle."""


class Entity(int):
    """An entity id. Compare and hash as int; the World keeps its name."""

    def __repr__(self) -> str:
        return f"Entity({int(self)})"


class System(Protocol):
    def update(self, world: World, dt: float) -> None: ...


class World:
    def __init__(self) -> None:
        self._next = 0
        self._names: dict[Entity, str] = {}
        self._components: dict[type, dict[Entity, Any]] = {}
        self._parent: dict[Entity, Entity | None] = {}
        self._children: dict[Entity, list[Entity]] = {}
        self._systems: list[tuple[int, int, Any]] = []
        self.time = 0.0
        self.hierarchy_version = 0
        self.version = 0  # bumped by every structural change: entities, components, parents
        # what the World's systems share about it (derived data such as batches, plans),
        # by key: one copy per World, gone with it, instead of module-level caches
        self.resources: dict[str, Any] = {}

    # entities

    def create_entity(self, name: str = "", parent: Entity | None = None) -> Entity:
        e = Entity(self._next)
        self._next += 1
        self._names[e] = name or f"entity{int(e)}"
        self.version += 1
        self._parent[e] = None
        self._children[e] = []
        if parent is not None:
            self.set_parent(e, parent)
        self.hierarchy_version += 1
        return e

    def destroy_entity(self, e: Entity) -> None:
        self._check(e)
        for child in list(self._children[e]):
            self.destroy_entity(child)
        self.set_parent(e, None)
        for store in self._components.values():
            store.pop(e, None)
        del self._names[e], self._parent[e], self._children[e]
        self.hierarchy_version += 1
        self.version += 1

    def entities(self) -> list[Entity]:
        return list(self._names)

    def name(self, e: Entity) -> str:
        self._check(e)
        return self._names[e]

    def find(self, name: str) -> Entity:
        for e, n in self._names.items():
            if n == name:
                return e
        raise EcsError(f"no entity named {name!r}")

    def _check(self, e: Entity) -> None:
        if e not in self._names:
            raise EcsError(f"unknown entity {int(e)}")

    # components

    def add(self, e: Entity, component: Any) -> Any:
        self._check(e)
        store = self._components.setdefault(type(component), {})
        if e in store:
            raise EcsError(
                f"entity {self._names[e]!r} already has a {type(component).__name__} component"
            )
        store[e] = component
        self.version += 1
        return component

    def replace(self, e: Entity, component: Any) -> Any:
        self._check(e)
        self._components.setdefault(type(component), {})[e] = component
        self.version += 1
        return component

    def get(self, e: Entity, kind: type[T]) -> T:
        self._check(e)
        try:
            return self._components[kind][e]
        except KeyError:
            raise EcsError(f"entity {self._names[e]!r} has no {kind.__name__} component") from None

    def try_get(self, e: Entity, kind: type[T]) -> T | None:
        self._check(e)
        return self._components.get(kind, {}).get(e)

    def has(self, e: Entity, kind: type) -> bool:
        return e in self._components.get(kind, {})

    def remove(self, e: Entity, kind: type) -> Any:
        self._check(e)
        try:
            removed = self._components[kind].pop(e)
            self.version += 1
            return removed
        except KeyError:
            raise EcsError(f"entity {self._names[e]!r} has no {kind.__name__} component") from None

    def query(self, *kinds: type) -> Iterator[tuple]:
        """(entity, component, ...) for every entity that has all the given kinds."""
        if not kinds:
            raise EcsError("query needs at least one component type")
        stores = [self._components.get(k, {}) for k in kinds]
        smallest = min(stores, key=len)
        for e in list(smallest):
            if all(e in s for s in stores):
                yield (e, *(s[e] for s in stores))

    # hierarchy

    def set_parent(self, child: Entity, parent: Entity | None) -> None:
        self._check(child)
        if parent is not None:
            self._check(parent)
            node: Entity | None = parent
            while node is not None:
                if node == child:
                    raise EcsError(
                        f"making {self._names[parent]!r} the parent of {self._names[child]!r} "
                        "would create a cycle in the hierarchy"
                    )
                node = self._parent[node]
        old = self._parent[child]
        if old is not None:
            self._children[old].remove(child)
        self._parent[child] = parent
        if parent is not None:
            self._children[parent].append(child)
        self.hierarchy_version += 1
        self.version += 1

    def parent(self, e: Entity) -> Entity | None:
        self._check(e)
        return self._parent[e]

    def children(self, e: Entity) -> list[Entity]:
        self._check(e)
        return list(self._children[e])

    def roots(self) -> list[Entity]:
        return [e for e, p in self._parent.items() if p is None]

    def walk(self, root: Entity | None = None) -> Iterator[Entity]:
        """Depth-first, parents before children (from every root when root is None)."""
        stack = list(reversed(self.roots() if root is None else [root]))
        while stack:
            e = stack.pop()
            yield e
            stack.extend(reversed(self._children[e]))

    # systems

    def add_system(self, system: Any, order: int | None = None) -> Any:
        if order is None:
            order = getattr(system, "order", 0)
        self._systems.append((order, len(self._systems), system))
        self._systems.sort(key=lambda item: (item[0], item[1]))
        return system

    def remove_system(self, system: Any) -> None:
        self._systems = [s for s in self._systems if s[2] is not system]

    @property
    def systems(self) -> list[Any]:
        return [s for _, _, s in self._systems]

    def get_system(self, kind: type[T]) -> T | None:
        for s in self.systems:
            if isinstance(s, kind):
                return s
        return None

    def update(self, dt: float) -> None:
        """Advance the world by dt seconds of wall-clock time."""
        self.time += dt
        for system in self.systems:
            system.update(self, dt)
