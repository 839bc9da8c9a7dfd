"""gustcli.rigs"""
